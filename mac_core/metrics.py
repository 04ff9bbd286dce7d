"""The exact metrics a Trainer records, compiled: J(θ), ‖∇J(θ)‖, the critic error and τ_mix(θ) (docs/design.md §5).

`exact.py` is the readable ground truth; this module computes the same numbers (to ~1e-10, tested) with
sparse solves, so a record costs about S^1.3 instead of S³, and with the GIL released: recording happens
hundreds of times per run while the page is being redrawn, and GIL-holding records starved the web server.

A record (`Recorder.__call__`):
1. numba builds P_π as a sparse matrix from the outcome tables (never the dense P[S, A, S']), and finds
   its closed classes (Tarjan's strongly connected components). Several closed classes (a deterministic
   policy that stays put, say) go to `exact.py`, whose `_multichain_limit` handles them.
2. With one closed class and a state k in it, B = (I − P_π) without row and column k is a nonsingular
   M-matrix. Then d solves dᵀ(I − P_π) = 0 as Bᵀ d₋ₖ = P_π(k, ·)₋ₖ with d_k = 1 (normalised after), and the
   differential value solves B h₋ₖ = (r_π − J)₋ₖ with h_k = 0, V = h − (d·h)·1. One LU factorisation of B
   (SciPy's SuperLU, which releases the GIL in both the factorisation and the solves; a fill-reducing
   order computed once per MDP, no pivoting: Gaussian elimination is stable on M-matrices) serves both.
3. numba finishes: ∇J = d π (Q − V) from the outcome tables, the critic error, and τ_mix on small chains.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import exact
from .mdp import TabularMDP

MIX_FAST_MAX_STATES = 400
"""Above this many reachable states τ_mix is left to `exact.mixing_time` (float32 products)."""
TAU_MAX_STATES = 900
"""Above this many reachable states τ_mix is not computed (recorded as NaN, "not computed"): it takes dense
matrix powers, S³ each — about 1 s on a 30×30 grid, over a minute on 60×60 (`python -m mac_core bench`)."""


@njit(cache=True, nogil=True)
def _flush(M):
    """Zero entries below 1e-30 (subnormals make products slow; see `exact._flush`)."""
    flat = M.ravel()
    for i in range(flat.size):
        if flat[i] < 1e-30:
            flat[i] = 0.0
    return M


# -- the sparse recorder -------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _softmax(theta):
    n, n_a = theta.shape
    pi = np.empty((n, n_a))
    for s in range(n):
        m = theta[s, 0]
        for a in range(1, n_a):
            m = max(m, theta[s, a])
        tot = 0.0
        for a in range(n_a):
            pi[s, a] = math.exp(theta[s, a] - m)
            tot += pi[s, a]
        for a in range(n_a):
            pi[s, a] /= tot
    return pi


@njit(cache=True, nogil=True)
def _sort_segment(keys, values, lo, hi):
    """Insertion sort of keys[lo:hi] (and values alongside, unless None): a row has at most a few entries."""
    for i in range(lo + 1, hi):
        key = keys[i]
        val = 0.0 if values is None else values[i]
        j = i - 1
        while j >= lo and keys[j] > key:
            keys[j + 1] = keys[j]
            if values is not None:
                values[j + 1] = values[j]
            j -= 1
        keys[j + 1] = key
        if values is not None:
            values[j + 1] = val


@njit(cache=True, nogil=True)
def _chain(pi, prob, nxt, R):
    """P_π in CSR (indptr, indices, data; positive entries only, columns sorted) and r_π, on the reachable
    states, from the outcome tables: P_π(i, j) = Σ_a π(a|i) Σ_k prob[i, a, k] [nxt[i, a, k] = j]."""
    n, n_a, n_k = prob.shape
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(n * n_a * n_k, dtype=np.int64)
    data = np.empty(n * n_a * n_k)
    r = np.zeros(n)
    acc = np.zeros(n)
    seen = np.zeros(n, dtype=np.bool_)
    nnz = 0
    for i in range(n):
        start = nnz
        for a in range(n_a):
            w = pi[i, a]
            r[i] += w * R[i, a]
            for k in range(n_k):
                p = w * prob[i, a, k]
                if p > 0.0:
                    j = nxt[i, a, k]
                    if not seen[j]:
                        seen[j] = True
                        indices[nnz] = j
                        nnz += 1
                    acc[j] += p
        _sort_segment(indices, None, start, nnz)
        for e in range(start, nnz):
            j = indices[e]
            data[e] = acc[j]
            acc[j] = 0.0
            seen[j] = False
        indptr[i + 1] = nnz
    return indptr, indices[:nnz], data[:nnz], r


@njit(cache=True, nogil=True)
def _closed_class(indptr, indices):
    """A state of the chain's only closed class, or -1 if it has several (Tarjan's strongly connected
    components, iterative; a component is closed when no edge leaves it)."""
    n = indptr.size - 1
    index = np.full(n, -1, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    comp = np.full(n, -1, dtype=np.int64)
    on_stack = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    call_node = np.empty(n, dtype=np.int64)
    call_edge = np.empty(n, dtype=np.int64)
    counter = 0
    top = 0
    n_comp = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack[top] = root
        top += 1
        on_stack[root] = True
        call_node[0] = root
        call_edge[0] = indptr[root]
        depth = 1
        while depth > 0:
            v = call_node[depth - 1]
            e = call_edge[depth - 1]
            if e < indptr[v + 1]:
                call_edge[depth - 1] = e + 1
                w = indices[e]
                if index[w] < 0:
                    index[w] = low[w] = counter
                    counter += 1
                    stack[top] = w
                    top += 1
                    on_stack[w] = True
                    call_node[depth] = w
                    call_edge[depth] = indptr[w]
                    depth += 1
                elif on_stack[w]:
                    low[v] = min(low[v], index[w])
            else:
                if low[v] == index[v]:
                    while True:
                        top -= 1
                        w = stack[top]
                        on_stack[w] = False
                        comp[w] = n_comp
                        if w == v:
                            break
                    n_comp += 1
                depth -= 1
                if depth > 0:
                    u = call_node[depth - 1]
                    low[u] = min(low[u], low[v])
    leaves = np.zeros(n_comp, dtype=np.bool_)
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            if comp[indices[e]] != comp[i]:
                leaves[comp[i]] = True
    closed = -1
    for c in range(n_comp):
        if not leaves[c]:
            if closed >= 0:
                return -1
            closed = c
    for i in range(n):
        if comp[i] == closed:
            return i
    return -1


@njit(cache=True, nogil=True)
def _reduced(indptr, indices, data, k, rank):
    """CSR of B' = Π (I − P_π)₋ₖ,₋ₖ Πᵀ (the rows and columns put in the fill-reducing order `rank`, state k
    dropped), which SciPy reads as the CSC of B'ᵀ. Returns (indptr, indices, data, pos): pos[i] is state
    i's place in B' (-1 for k)."""
    n = indptr.size - 1
    rk = rank[k]
    pos = np.empty(n, dtype=np.int64)
    for i in range(n):
        pos[i] = rank[i] - (rank[i] > rk)
    pos[k] = -1
    inv = np.empty(n - 1, dtype=np.int64)
    for i in range(n):
        if i != k:
            inv[pos[i]] = i
    b_ptr = np.zeros(n, dtype=np.int64)
    b_idx = np.empty(indices.size + n, dtype=np.int32)
    b_val = np.empty(indices.size + n)
    nnz = 0
    for row in range(n - 1):
        i = inv[row]
        start = nnz
        diag = 1.0
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            if j == i:
                diag -= data[e]
            elif j != k:
                b_idx[nnz] = pos[j]
                b_val[nnz] = -data[e]
                nnz += 1
        b_idx[nnz] = row
        b_val[nnz] = diag
        nnz += 1
        _sort_segment(b_idx, b_val, start, nnz)
        b_ptr[row + 1] = nnz
    return b_ptr, b_idx[:nnz], b_val[:nnz], pos


@njit(cache=True, nogil=True)
def _d_rhs(indptr, indices, data, k, pos):
    """P_π(k, j) for j ≠ k, in B's order: the right-hand side of Bᵀ d₋ₖ = P_π(k, ·)₋ₖ."""
    rhs = np.zeros(indptr.size - 2)
    for e in range(indptr[k], indptr[k + 1]):
        j = indices[e]
        if j != k:
            rhs[pos[j]] = data[e]
    return rhs


@njit(cache=True, nogil=True)
def _stationary_from(x, k, pos, indptr, indices, data):
    """d from the solution x of Bᵀ x = P_π(k, ·)₋ₖ (d_k = 1 before normalising); ok if d ≥ 0 and dP = d."""
    n = pos.size
    d = np.empty(n)
    for i in range(n):
        d[i] = 1.0 if i == k else x[pos[i]]
    ok = np.all(np.isfinite(d)) and d.min() >= -1e-8 * d.max()
    d = np.maximum(d, 0.0)
    d /= d.sum()
    dP = np.zeros(n)
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            dP[indices[e]] += d[i] * data[e]
    ok = ok and np.abs(dP - d).max() <= 1e-8
    return ok, d


@njit(cache=True, nogil=True)
def _v_rhs(r, J, k, pos):
    rhs = np.empty(pos.size - 1)
    for i in range(pos.size):
        if i != k:
            rhs[pos[i]] = r[i] - J
    return rhs


@njit(cache=True, nogil=True)
def _finish(y, k, pos, d, J, pi, prob, nxt, R, reach, n_states, tabular, phi, omega):
    """V from the solution y of B h₋ₖ = (r_π − J)₋ₖ, then ‖∇J‖ and the critic error."""
    n, n_a, n_k = prob.shape
    h = np.empty(n)
    for i in range(n):
        h[i] = 0.0 if i == k else y[pos[i]]
    v = h - d @ h  # d·V = 0
    ok = np.all(np.isfinite(v))
    g2 = 0.0
    for i in range(n):
        if d[i] == 0.0:
            continue
        for a in range(n_a):
            q = R[i, a] - J
            for j in range(n_k):
                q += prob[i, a, j] * v[nxt[i, a, j]]
            g = d[i] * pi[i, a] * (q - v[i])
            g2 += g * g
    # critic error: e = Φω − V on the reachable states (d is zero elsewhere), d-centred, d-weighted norm
    e = np.empty(n)
    for i in range(n):
        s = reach[i]
        if tabular:
            e[i] = omega[s] - v[i]
        else:
            t = 0.0
            for j in range(omega.size):
                t += phi[s, j] * omega[j]
            e[i] = t - v[i]
    e -= d @ e
    crit = math.sqrt(d @ (e * e))
    return ok, math.sqrt(g2), crit


@njit(cache=True, nogil=True)
def _dense(indptr, indices, data):
    n = indptr.size - 1
    P = np.zeros((n, n))
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            P[i, indices[e]] = data[e]
    return P


class Recorder:
    """The exact metrics of one MDP and feature map Φ, for many (θ, ω): the per-MDP work (the outcome
    tables on the reachable states, whether Φ is one-hot, a fill-reducing order) is done once.

    `recorder(theta, omega, with_tau, cap)` → (J, ‖∇J‖, critic error, τ_mix or None), equal to
    `exact.diagnose` / `exact.critic_error` / `exact.mixing_time` (τ only if asked; math.inf when not mixed
    by `cap`; math.nan, "not computed", above `TAU_MAX_STATES`). Whatever the fast path cannot solve (several closed classes, a failed check) `exact.py`
    computes, so a record is never NaN and never raises for a finite θ.
    """

    def __init__(self, mdp: TabularMDP, phi: np.ndarray):
        self.mdp = mdp
        self.phi = np.ascontiguousarray(phi, dtype=np.float64)
        reach = np.flatnonzero(mdp.reachable)
        remap = np.full(mdp.n_states, -1, dtype=np.int64)
        remap[reach] = np.arange(len(reach))
        self.reach = reach
        self.prob = np.ascontiguousarray(mdp.out_prob[reach])
        nxt = remap[mdp.out_next[reach]]
        nxt[self.prob == 0] = 0  # padding entries (probability 0) may point anywhere
        self.nxt = np.ascontiguousarray(nxt)
        self.R = np.ascontiguousarray(mdp.R[reach])
        n_s = mdp.n_states
        self.tabular = self.phi.shape == (n_s, n_s) and _is_identity(self.phi)
        self.rank = _fill_reducing_rank(self.prob, self.nxt, self.R)
        self.fallbacks = 0
        """How many records `exact.py` computed (the fast path could not)."""

    def __call__(self, theta, omega, with_tau: bool, cap: int):
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        omega = np.ascontiguousarray(omega, dtype=np.float64)
        out = self._fast(theta, omega, with_tau, cap) if len(self.reach) > 1 else None
        if out is None:
            self.fallbacks += 1
            out = self._exact(theta, omega, with_tau, cap)
        return out

    def _fast(self, theta, omega, with_tau, cap):
        import scipy.sparse as sp  # (imported when first used: it doubles the import time of mac_core)
        import scipy.sparse.linalg as spla

        pi = _softmax(theta[self.reach])
        indptr, indices, data, r = _chain(pi, self.prob, self.nxt, self.R)
        k = _closed_class(indptr, indices)
        if k < 0:
            return None
        b_ptr, b_idx, b_val, pos = _reduced(indptr, indices, data, k, self.rank)
        n = len(pos) - 1
        Bt = sp.csc_matrix((b_val, b_idx, b_ptr), shape=(n, n))  # the CSR of B' read as the CSC of B'ᵀ
        try:
            lu = spla.splu(Bt, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular: cannot happen with one closed class, but never raise
            return None
        ok, d = _stationary_from(lu.solve(_d_rhs(indptr, indices, data, k, pos)), k, pos, indptr, indices, data)
        if not ok:
            return None
        J = float(d @ r)
        y = lu.solve(_v_rhs(r, J, k, pos), trans="T")
        ok, g, crit = _finish(
            y,
            k,
            pos,
            d,
            J,
            pi,
            self.prob,
            self.nxt,
            self.R,
            self.reach,
            self.mdp.n_states,
            self.tabular,
            self.phi,
            omega,
        )
        if not ok:
            return None
        tau = None
        if with_tau and n + 1 > TAU_MAX_STATES:
            tau = math.nan
        elif with_tau:
            if n + 1 <= MIX_FAST_MAX_STATES:
                t = _mixing(_dense(indptr, indices, data), d, 0.25, cap)
            else:
                t = exact.mixing_time(self.mdp, exact.softmax(theta), cap=cap)
                t = -1 if t is None else t
            tau = math.inf if t < 0 else float(t)
        return J, float(g), float(crit), tau

    def _exact(self, theta, omega, with_tau, cap):
        diag = exact.diagnose(self.mdp, theta)
        pi = exact.softmax(theta)
        crit = exact.critic_error(self.mdp, pi, self.phi, omega, V=diag.V, d=diag.d)
        tau = None
        if with_tau and len(self.reach) > TAU_MAX_STATES:
            tau = math.nan
        elif with_tau:
            t = exact.mixing_time(self.mdp, pi, cap=cap)
            tau = math.inf if t is None else float(t)
        return float(diag.J), float(diag.grad_norm), float(crit), tau


def _is_identity(phi: np.ndarray) -> bool:
    """Is Φ the one-hot (tabular) feature map? Then Φω is ω itself (no S×S product per record)."""
    n = phi.shape[0]
    return bool(np.all(np.diagonal(phi) == 1.0) and np.count_nonzero(phi) == n)


def _fill_reducing_rank(prob, nxt, R) -> np.ndarray:
    """rank[i]: state i's place in a fill-reducing elimination order of I − P_π, computed once per MDP by
    SuperLU's minimum degree on the pattern of Bᵀ + B under the uniform policy (every action's edges; a
    policy's own pattern is a subset)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n, n_a, _ = prob.shape
    if n <= 2:
        return np.arange(n)
    indptr, indices, data, _ = _chain(np.full((n, n_a), 1.0 / n_a), prob, nxt, R)
    M = sp.eye(n, format="csr") - 0.5 * sp.csr_matrix((data, indices, indptr), shape=(n, n))  # nonsingular
    lu = spla.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu.perm_c.astype(np.int64)  # perm_c[i] is the column state i moves to


def average_reward(mdp: TabularMDP, theta: np.ndarray) -> float:
    """J of the softmax policy θ by the sparse path (`exact.average_reward` is dense: ~10 s on 60×60)."""
    phi = np.zeros((mdp.n_states, 1))
    return Recorder(mdp, phi)(theta, np.zeros(1), False, 0)[0]


def record_metrics(
    mdp: TabularMDP, theta: np.ndarray, phi: np.ndarray, omega: np.ndarray, with_tau: bool, cap: int
) -> tuple[float, float, float, float | None]:
    """(J, ‖∇J‖, critic error, τ_mix or None) of the softmax policy θ with critic ω, once (a Trainer keeps
    a `Recorder` instead, which does the per-MDP work once)."""
    return Recorder(mdp, phi)(theta, omega, with_tau, cap)


# -- the dense recorder it replaced (two dense solves, S³) ----------------------------------------------
@njit(cache=True, nogil=True)
def _mixing(P, d, eps, cap):
    """`exact.mixing_time` in float64: squaring brackets τ, a binary search over the powers finishes it.
    Returns -1 when not mixed by `cap`."""
    n = d.size

    def worst(X):
        w = 0.0
        for i in range(X.shape[0]):
            t = 0.0
            for j in range(n):
                t += abs(X[i, j] - d[j])
            w = max(w, 0.5 * t)
        return w

    def rows_above(X):
        keep = np.zeros(X.shape[0], dtype=np.bool_)
        for i in range(X.shape[0]):
            t = 0.0
            for j in range(n):
                t += abs(X[i, j] - d[j])
            keep[i] = 0.5 * t > eps
        return X[keep]

    if worst(np.eye(n)) <= eps:
        return 0
    if worst(P) <= eps:
        return 1
    powers = [P.copy()]
    while True:
        if 2 ** (len(powers) - 1) >= cap:
            return -1
        nxt = _flush(powers[-1] @ powers[-1])
        powers.append(nxt)
        if worst(nxt) <= eps:
            break
    k = len(powers) - 1
    lo = 2 ** (k - 1)
    X = rows_above(powers[k - 1])
    for j in range(k - 2, -1, -1):
        cand = _flush(np.ascontiguousarray(X) @ powers[j])
        if worst(cand) > eps:
            lo += 2**j
            X = rows_above(cand)
    tau = lo + 1
    return tau if tau <= cap else -1


@njit(cache=True, nogil=True)
def _dense_metrics(P, R, reach, theta, phi, omega):
    """(ok, J, ‖∇J‖, critic error, P_π restricted, d restricted) by two dense solves: the recorder before
    the sparse one, kept for `bench` (old against new, same run) and for the agreement tests."""
    n_s, n_a = theta.shape
    n = reach.size
    pi = np.empty((n_s, n_a))
    for s in range(n_s):
        m = theta[s, 0]
        for a in range(1, n_a):
            m = max(m, theta[s, a])
        tot = 0.0
        for a in range(n_a):
            pi[s, a] = math.exp(theta[s, a] - m)
            tot += pi[s, a]
        for a in range(n_a):
            pi[s, a] /= tot
    Pr = np.zeros((n, n))
    r = np.zeros(n)
    for i in range(n):
        s = reach[i]
        for a in range(n_a):
            w = pi[s, a]
            r[i] += w * R[s, a]
            for j in range(n):
                Pr[i, j] += w * P[s, a, reach[j]]
    # stationary law: (I − Pᵀ) d = 0 with the last equation replaced by Σ d = 1
    M = np.eye(n) - Pr.T
    M[n - 1, :] = 1.0
    rhs = np.zeros(n)
    rhs[n - 1] = 1.0
    d = np.linalg.solve(M, rhs)
    resid = np.abs(Pr.T @ d - d).max()
    ok = np.all(np.isfinite(d)) and resid <= 1e-8 and d.min() >= -1e-8
    d = np.maximum(d, 0.0)
    d /= d.sum()
    J = d @ r
    # differential values: (I − P + 1dᵀ) V = r − J
    Z = np.eye(n) - Pr
    for i in range(n):
        Z[i, :] += d
    v = np.linalg.solve(Z, r - J)
    V = np.zeros(n_s)
    for i in range(n):
        V[reach[i]] = v[i]
    g2 = 0.0
    for i in range(n):
        s = reach[i]
        for a in range(n_a):
            q = R[s, a] - J
            for j in range(n):
                q += P[s, a, reach[j]] * v[j]
            g = d[i] * pi[s, a] * (q - v[i])
            g2 += g * g
    e = phi @ omega - V
    dfull = np.zeros(n_s)
    for i in range(n):
        dfull[reach[i]] = d[i]
    e -= dfull @ e
    crit = math.sqrt(dfull @ (e * e))
    return ok, J, math.sqrt(g2), crit, Pr, d


def dense_record_metrics(mdp, theta, phi, omega) -> tuple[float, float, float] | None:
    """(J, ‖∇J‖, critic error) by the old dense path (None where it cannot solve); for `bench` and tests."""
    reach = np.flatnonzero(mdp.reachable)
    try:
        ok, J, g, crit, _, _ = _dense_metrics(mdp.P, mdp.R, reach, theta, phi, omega)
    except Exception:  # numba's solve raises on a singular matrix
        return None
    return (float(J), float(g), float(crit)) if ok else None
