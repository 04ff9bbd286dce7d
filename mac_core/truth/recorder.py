"""The exact metrics a Trainer records, compiled: J(θ), ‖∇J(θ)‖, the critic error and τ_mix(θ) (docs/design.md §5).

`exact.py` is the readable ground truth; this module computes the same numbers (to ~1e-10, tested) with a
compiled sparse LU, so a record costs about S^1.3 instead of S³, in one numba call that releases the GIL:
recording happens hundreds of times per run while the page is being redrawn, and GIL-holding records
starved the web server.

Once per MDP (`Recorder.__init__`): the outcome tables on the reachable states, the pattern that holds every
policy's P_π (the uniform policy's) with the slot each outcome adds to, a fill-reducing order (SuperLU's
minimum degree, once) and the filled pattern of the LU factors (`sparse_lu.symbolic`).
A record (`Recorder.__call__`, `_record`):
1. P_π's values are written into its fixed pattern from the outcome tables (never the dense P[S, A, S']),
   and its closed classes found (Tarjan's strongly connected components over the positive entries).
   Several closed classes (a deterministic policy that stays put, say) go to `exact.py`, whose
   `_multichain_limit` handles them.
2. With one closed class and a state k in it, B = (I − P_π) without row and column k is a nonsingular
   M-matrix. Then d solves dᵀ(I − P_π) = 0 as Bᵀ d₋ₖ = P_π(k, ·)₋ₖ with d_k = 1 (normalised after), and the
   differential value solves B h₋ₖ = (r_π − J)₋ₖ with h_k = 0, V = h − (d·h)·1. One LU factorisation of B
   (`sparse_lu.lu_factor`: values into the precomputed filled pattern, no pivoting: Gaussian elimination is stable on
   M-matrices) serves both; row and column k are replaced by the identity's so the pattern never changes.
3. ∇J = d π (Q − V) from the outcome tables, the critic error, and τ_mix on small chains.
No dense path for small chains: at 35 and 99 states the whole sparse record (10 and 25 µs) costs less than
the two dense solves alone (16 and 120 µs, measured with numba's np.linalg.solve).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mac_core.model.features import is_one_hot
from mac_core.model.mdp import TabularMDP

from . import exact, sparse_lu
from .libm import bind_c_math

bind_c_math()  # before any compiled code is loaded

SPARSE_LU_SHA256 = "d1502fa66a4976e35758e0658a5c7880e98cc8d7847a6096fe25f4c01b9e209b"
"""The hash of `sparse_lu.py`, whose compiled functions this module's call: numba's cache of this file does not
see a change there, so a change there must change this line (a test checks it), and numba then recompiles."""

TAU_MAX_STATES = 900
"""Above this many reachable states τ_mix is not computed (recorded as NaN, "not computed"): it takes dense
matrix powers, S³ each — about 1 s on a 30×30 grid, over a minute on 60×60 (`python -m mac_core bench`)."""


@njit(cache=True, nogil=True)
def _drop_tiny(M):
    """`exact.drop_tiny` compiled: zero the entries below 1e-30 in place (subnormals make products slow)."""
    flat = M.ravel()
    for i in range(flat.size):
        if flat[i] < 1e-30:
            flat[i] = 0.0
    return M


# -- the sparse recorder -------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _softmax_rows(theta, rows):
    """π(·|rows[i]) of the softmax logits θ, row i for state rows[i]."""
    n_a = theta.shape[1]
    pi = np.empty((rows.size, n_a))
    for i in range(rows.size):
        s = rows[i]
        m = theta[s, 0]
        for a in range(1, n_a):
            m = max(m, theta[s, a])
        tot = 0.0
        for a in range(n_a):
            pi[i, a] = math.exp(theta[s, a] - m)
            tot += pi[i, a]
        for a in range(n_a):
            pi[i, a] /= tot
    return pi


@njit(cache=True, nogil=True)
def _pattern(prob, nxt):
    """The CSR pattern (ptr, idx; columns sorted) holding every policy's P_π on the reachable states (an
    edge i → j wherever some outcome of some action has probability > 0), and slot[i, a, o]: the entry
    outcome o of (i, a) adds to (-1 where its probability is 0)."""
    n, n_a, n_o = prob.shape
    ptr = np.zeros(n + 1, dtype=np.int64)
    idx = np.empty(n * n_a * n_o, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        top = ptr[i]
        for a in range(n_a):
            for o in range(n_o):
                j = nxt[i, a, o]
                if prob[i, a, o] > 0.0 and not seen[j]:
                    seen[j] = True
                    idx[top] = j
                    top += 1
        idx[ptr[i] : top].sort()
        for e in range(ptr[i], top):
            seen[idx[e]] = False
        ptr[i + 1] = top
    idx = idx[: ptr[n]].copy()
    slot = np.full((n, n_a, n_o), -1, dtype=np.int64)
    for i in range(n):
        for a in range(n_a):
            for o in range(n_o):
                if prob[i, a, o] > 0.0:
                    slot[i, a, o] = sparse_lu.slot(ptr, idx, i, nxt[i, a, o])
    return ptr, idx, slot


@njit(cache=True, nogil=True)
def _closed_class(indptr, indices, data):
    """A state of the chain's only closed class, or -1 if it has several (Tarjan's strongly connected
    components, iterative, over the entries with data > 0; a component is closed when no edge leaves it)."""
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
                if not data[e] > 0.0:
                    continue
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
            if data[e] > 0.0 and comp[indices[e]] != comp[i]:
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
def _finish(y, k, pos, d, J, pi, prob, nxt, R, reach, tabular, phi, omega, grad):
    """V from the solution y of B h₋ₖ = (r_π − J)₋ₖ, then ‖∇J‖ and the critic error; ∂J/∂θ[reach[i], a]
    into grad[i, a] (the logits' gradient, which the networks' ∇J is backprop of)."""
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
            grad[i, a] = g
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
def _record(theta, omega, reach, prob, nxt, R, tabular, phi, grad, ptr, idx, slot, rank, f_ptr, f_idx, f_diag, of_p):
    """One record on the fast path: (status, J, ‖∇J‖, critic error, P_π's values on (ptr, idx), d); ∂J/∂θ on
    the reachable states into grad (n, A; zero where d is).
    status 0: done; 1: several closed classes; 2: a solve failed its check (the caller asks exact.py)."""
    n, n_a, n_o = prob.shape
    pi = _softmax_rows(theta, reach)
    data = np.zeros(idx.size)
    r = np.zeros(n)
    for i in range(n):
        for a in range(n_a):
            w = pi[i, a]
            r[i] += w * R[i, a]
            for o in range(n_o):
                p = w * prob[i, a, o]
                if p > 0.0:
                    data[slot[i, a, o]] += p
    k = _closed_class(ptr, idx, data)
    if k < 0:
        return 1, 0.0, 0.0, 0.0, data, r
    # M = Π (I − P_π) Πᵀ with state k's row and column replaced by the identity's: B, and a decoupled 1
    vals = np.zeros(f_idx.size)
    for i in range(n):
        vals[f_diag[rank[i]]] = 1.0
    for i in range(n):
        if i != k:
            for e in range(ptr[i], ptr[i + 1]):
                if idx[e] != k:
                    vals[of_p[e]] -= data[e]
    if not sparse_lu.lu_factor(f_ptr, f_idx, f_diag, vals):
        return 2, 0.0, 0.0, 0.0, data, r
    x = np.zeros(n)  # Bᵀ d₋ₖ = P_π(k, ·)₋ₖ
    for e in range(ptr[k], ptr[k + 1]):
        if idx[e] != k:
            x[rank[idx[e]]] = data[e]
    ok, d = _stationary_from(sparse_lu.lu_solve_transposed(f_ptr, f_idx, f_diag, vals, x), k, rank, ptr, idx, data)
    if not ok:
        return 2, 0.0, 0.0, 0.0, data, d
    J = d @ r
    y = np.empty(n)  # B h₋ₖ = (r_π − J)₋ₖ
    for i in range(n):
        y[rank[i]] = r[i] - J
    y[rank[k]] = 0.0
    sparse_lu.lu_solve(f_ptr, f_idx, f_diag, vals, y)
    ok, g, crit = _finish(y, k, rank, d, J, pi, prob, nxt, R, reach, tabular, phi, omega, grad)
    return (0 if ok else 2), J, g, crit, data, d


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
    tables on the reachable states, whether Φ is one-hot, P_π's pattern, a fill-reducing order and the
    filled pattern of the LU factors) is done once; a record writes values into fixed slots and solves.
    Read-only after construction, so the threads of a Trainer share one.

    `recorder(theta, omega, with_tau, cap)` → (J, ‖∇J‖, critic error, τ_mix or None), equal to
    `exact.diagnose` / `exact.critic_error` / `exact.mixing_time` (τ only if asked; math.inf when not mixed
    by `cap`; math.nan, "not computed", above `TAU_MAX_STATES`). Whatever the fast path cannot solve (several closed classes, a failed check) `exact.py`
    computes, so a record is never NaN and never raises for a finite θ.
    """

    def __init__(self, mdp: TabularMDP, phi: np.ndarray):
        self.mdp = mdp
        self.phi = phi  # as given (exact.py's fallback reads it)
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
        self.tabular = phi.shape == (n_s, n_s) and is_one_hot(phi)
        # the compiled record reads Φ only for other features (one-hot: Φω is ω; no S×S copy)
        self._phi = np.zeros((1, 1)) if self.tabular else np.ascontiguousarray(phi, dtype=np.float64)
        self.ptr, self.idx, self.slot = _pattern(self.prob, self.nxt)
        self.rank = sparse_lu.fill_reducing_rank(self.ptr, self.idx)
        self.lu = sparse_lu.lu_layout(self.ptr, self.idx, self.rank)
        self.fallbacks = 0
        """How many records `exact.py` computed (the fast path could not)."""

    def __call__(self, theta, omega, with_tau: bool, cap: int, grad: np.ndarray | None = None):
        """The record of (θ, ω); with `grad` (an (S, A) array) the exact ∂J/∂θ of the softmax logits θ is
        written into it too (what the networks' ∇J is backprop of, `exact.network_gradient`)."""
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        omega = np.ascontiguousarray(omega, dtype=np.float64)
        out = self._fast(theta, omega, with_tau, cap, grad) if len(self.reach) > 1 else None
        if out is None:
            self.fallbacks += 1
            out = self._exact(theta, omega, with_tau, cap, grad)
        return out

    def _fast(self, theta, omega, with_tau, cap, grad=None):
        g_reach = np.zeros((len(self.reach), self.prob.shape[1]))
        status, J, g, crit, data, d = _record(
            theta,
            omega,
            self.reach,
            self.prob,
            self.nxt,
            self.R,
            self.tabular,
            self._phi,
            g_reach,
            self.ptr,
            self.idx,
            self.slot,
            self.rank,
            *self.lu,
        )
        if status:
            return None
        if grad is not None:
            grad[:] = 0.0
            grad[self.reach] = g_reach
        tau = None
        n = len(self.reach)
        if with_tau and n > TAU_MAX_STATES:
            tau = math.nan
        elif with_tau:
            if n <= exact.MIX_FLOAT32_ABOVE:
                t = _mixing(_dense(self.ptr, self.idx, data), d, 0.25, cap)
            else:
                t = exact.mixing_time(self.mdp, exact.softmax(theta), cap=cap)
                t = -1 if t is None else t
            tau = math.inf if t < 0 else float(t)
        return float(J), float(g), float(crit), tau

    def _exact(self, theta, omega, with_tau, cap, grad=None):
        diag = exact.diagnose(self.mdp, theta)
        if grad is not None:
            grad[:] = diag.grad
        pi = exact.softmax(theta)
        crit = exact.critic_error(self.mdp, pi, self.phi, omega, V=diag.V, d=diag.d)
        tau = None
        if with_tau and len(self.reach) > TAU_MAX_STATES:
            tau = math.nan
        elif with_tau:
            t = exact.mixing_time(self.mdp, pi, cap=cap)
            tau = math.inf if t is None else float(t)
        return float(diag.J), float(diag.grad_norm), float(crit), tau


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


# -- the dense recorder (two dense solves, S³): what the sparse one is checked and timed against --------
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
        nxt = _drop_tiny(powers[-1] @ powers[-1])
        powers.append(nxt)
        if worst(nxt) <= eps:
            break
    k = len(powers) - 1
    lo = 2 ** (k - 1)
    X = rows_above(powers[k - 1])
    for j in range(k - 2, -1, -1):
        cand = _drop_tiny(np.ascontiguousarray(X) @ powers[j])
        if worst(cand) > eps:
            lo += 2**j
            X = rows_above(cand)
    tau = lo + 1
    return tau if tau <= cap else -1
