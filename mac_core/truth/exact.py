"""Exact ground truth for a tabular MDP and a policy (docs/design.md §3): what the theory talks about.

Conventions. `pi` is an (S, A) array of action probabilities, `theta` an (S, A) array of softmax logits.
Everything is about the chain started from `mdp.initial`: states it can never reach (a cell walled in,
the goal cell, which the continuing task never occupies) get d = 0 and V = 0 and are left out of the
mixing time. Linear systems are solved directly, never iterated, except J* (relative value iteration).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from mac_core.model import network
from mac_core.model.mdp import TabularMDP


def softmax(theta: np.ndarray) -> np.ndarray:
    """Row-wise softmax π(a|s) = exp θ[s,a] / Σ_b exp θ[s,b] (stable for large logits)."""
    z = np.asarray(theta, dtype=np.float64)
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def uniform_policy(mdp: TabularMDP) -> np.ndarray:
    return np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)


def policy_chain(mdp: TabularMDP, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P_π(s, s') = Σ_a π(a|s) P(s, a, s') and r_π(s) = Σ_a π(a|s) R(s, a) (dense (S, S), summed from the
    outcome tables: the dense P[S, A, S'] is never needed)."""
    pi = _check_pi(mdp, pi)
    P_pi = np.zeros((mdp.n_states, mdp.n_states))
    rows = np.broadcast_to(np.arange(mdp.n_states)[:, None, None], mdp.out_next.shape)
    np.add.at(P_pi, (rows, mdp.out_next), pi[:, :, None] * mdp.out_prob)
    return P_pi, (pi * mdp.R).sum(axis=1)


def stationary_distribution(mdp: TabularMDP, pi: np.ndarray) -> np.ndarray:
    """d_π with d P_π = d, Σ d = 1, of the chain started from `mdp.initial`."""
    P_pi, _ = policy_chain(mdp, pi)
    return _stationary(mdp, P_pi, _full(pi))


def average_reward(mdp: TabularMDP, pi: np.ndarray) -> float:
    """J(π) = d_π · r_π, the long-run average reward."""
    P_pi, r_pi = policy_chain(mdp, pi)
    return float(_stationary(mdp, P_pi, _full(pi)) @ r_pi)


def differential_values(mdp: TabularMDP, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, Q): (I − P_π) V = r_π − J·1 with d·V = 0; Q(s,a) = R(s,a) − J + Σ_s' P(s,a,s') V(s')."""
    return _solve_values(mdp, pi)[2:4]


def policy_gradient(mdp: TabularMDP, theta: np.ndarray) -> np.ndarray:
    """Exact ∇_θ J for the tabular softmax: ∂J/∂θ[s,a] = d(s) π(a|s) (Q(s,a) − V(s))."""
    pi = softmax(theta)
    d, _, V, Q = _solve_values(mdp, pi)
    return d[:, None] * pi * (Q - V[:, None])


@dataclass(frozen=True)
class Diagnostics:
    """Exact quantities of one policy, computed together (one stationary solve, one value solve)."""

    J: float
    """Average reward J(θ)."""
    d: np.ndarray
    """Stationary distribution (S,)."""
    V: np.ndarray
    """Differential value (S,), with d·V = 0."""
    Q: np.ndarray
    """Differential action value (S, A)."""
    grad: np.ndarray
    """Exact policy gradient ∇J (S, A) for softmax logits."""

    @property
    def grad_norm(self) -> float:
        return float(np.linalg.norm(self.grad))


def diagnose(mdp: TabularMDP, theta: np.ndarray) -> Diagnostics:
    """J, d, V, Q and ∇J of the softmax policy with logits `theta`, in one go."""
    pi = softmax(theta)
    d, J, V, Q = _solve_values(mdp, pi)
    return Diagnostics(J=J, d=d, V=V, Q=Q, grad=d[:, None] * pi * (Q - V[:, None]))


def network_gradient(mdp: TabularMDP, theta: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Exact ∇_θ J for the actor network θ (features "mlp", `network.py`) on inputs X: by the policy-gradient
    theorem ∇J = Σ_s d(s) Σ_a π(a|s) Q(s,a) ∇_θ log π(a|s) = Σ_{s,a} ∂J/∂z[s,a] ∇_θ z[s,a], with z the
    network's logits and ∂J/∂z the tabular softmax gradient d π (Q − V) (Σ_a π ∇log π = 0 removes V), i.e.
    backprop of that (S, A) table through the network over all states."""
    logits, cache = network.forward(theta, X, mdp.n_actions)
    return network.backward(theta, X, cache, policy_gradient(mdp, logits))


# -- the critic: TD(0) fixed point and an error that ignores constants --------------------------------
def td_fixed_point(mdp: TabularMDP, pi: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """ω* solving A ω = b, A = Φᵀ D (Φ − P_π Φ), b = Φᵀ D (r_π − J·1).

    With one-hot (or any constant-spanning) features A is singular: constants are in its null space, so
    the critic is defined only up to a constant; the minimum-norm solution is returned.
    """
    P_pi, r_pi = policy_chain(mdp, pi)
    d = _stationary(mdp, P_pi, _full(pi))
    J = float(d @ r_pi)
    phi = np.asarray(phi, dtype=np.float64)
    A = phi.T @ (d[:, None] * (phi - P_pi @ phi))
    b = phi.T @ (d * (r_pi - J))
    return np.linalg.lstsq(A, b, rcond=None)[0]


def critic_error(mdp: TabularMDP, pi: np.ndarray, phi: np.ndarray, omega: np.ndarray, V=None, d=None) -> float:
    """‖Φω − V‖ in the d-weighted norm after removing the d-weighted mean (constants don't count)."""
    if V is None or d is None:
        d, _, V, _ = _solve_values(mdp, pi)
    e = np.asarray(phi) @ np.asarray(omega) - V
    e = e - d @ e
    return float(np.sqrt(d @ (e * e)))


# -- mixing ------------------------------------------------------------------------------------------
TAU_CAP = 10_000
"""Mixing times beyond this are reported as not mixed (None; recorded as infinite)."""


def mixing_time(mdp: TabularMDP, pi: np.ndarray, eps: float = 0.25, cap: int = TAU_CAP) -> int | None:
    """τ_mix(ε) = min{t : max_s ‖P_π^t(s,·) − d_π‖_TV ≤ ε}, or None if the chain has not mixed by `cap`.

    Periodic chains never mix and slow ones may not by the cap: both give None, never a hang. The
    distance is non-increasing in t (row by row), so repeated squaring brackets τ in (2^(k-1), 2^k] and a
    binary search over products of the stored powers finishes it; rows already within ε are dropped.
    """
    if not (0 < eps < 1):
        raise ValueError("eps must be in (0, 1)")
    P_pi, _ = policy_chain(mdp, pi)
    reach = mdp.reachable
    d = _stationary(mdp, P_pi, _full(pi))[reach]
    # On big chains float32 halves the cost of the products (distances then agree with float64 to ~1e-5,
    # so only a chain whose distance is that close to eps at the crossing could come out one step off);
    # small chains, where time does not matter, stay in float64.
    dtype = np.float32 if len(d) > MIX_FLOAT32_ABOVE else np.float64
    P_pi = P_pi[np.ix_(reach, reach)].astype(dtype)
    d_t = d.astype(dtype)

    def tv(M):
        return 0.5 * np.abs(M - d_t).sum(axis=1, dtype=np.float64)

    if tv(np.eye(len(d))).max() <= eps:
        return 0
    powers = [P_pi]  # powers[k] = P^(2^k)
    if tv(P_pi).max() <= eps:
        return 1
    while True:
        if 2 ** (len(powers) - 1) >= cap:
            return None
        powers.append(drop_tiny(powers[-1] @ powers[-1]))
        if tv(powers[-1]).max() <= eps:
            break
    k = len(powers) - 1
    lo = 2 ** (k - 1)  # distance at lo is > eps, at 2^k it is <= eps
    X = powers[k - 1]
    X = X[tv(X) > eps]
    for j in range(k - 2, -1, -1):
        cand = drop_tiny(X @ powers[j])
        dist = tv(cand)
        if dist.max() > eps:
            lo += 2**j
            X = cand[dist > eps]
    tau = lo + 1
    return tau if tau <= cap else None


def drop_tiny(M: np.ndarray, below: float = 1e-30) -> np.ndarray:
    """Zero the entries below `below` in place. Sharp policies make P^t full of tiny numbers that decay
    into subnormals, which make matrix products ~80× slower; dropping them moves a TV distance by at
    most S·below (`recorder._drop_tiny` is the compiled twin)."""
    M[M < below] = 0.0
    return M


MIX_FLOAT32_ABOVE = 400
"""`mixing_time` multiplies in float32 above this many reachable states (30×30 grids), float64 below; the
recorder's compiled twin (`recorder._mixing`, float64) serves up to this size and leaves larger chains here."""


def tv_curve(mdp: TabularMDP, pi: np.ndarray, t_max: int, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(t, max_s ‖P_π^t(s,·) − d_π‖_TV) for t from 0 to t_max, at up to `points` evenly spaced times."""
    t_max = int(t_max)
    P_pi, _ = policy_chain(mdp, pi)
    reach = mdp.reachable
    d = _stationary(mdp, P_pi, _full(pi))[reach]
    P_pi = P_pi[np.ix_(reach, reach)]
    stride = max(1, -(-t_max // points))
    step = drop_tiny(np.linalg.matrix_power(P_pi, stride))
    ts = np.arange(0, t_max + 1, stride)
    out = np.empty(len(ts))
    M = np.eye(len(d))
    for i in range(len(ts)):
        out[i] = 0.5 * np.abs(M - d).sum(axis=1).max()
        M = drop_tiny(M @ step)
    return ts, out


# -- the optimum --------------------------------------------------------------------------------------
class NotConverged(RuntimeError):
    """`optimal_average_reward` reached `max_iter` before its bounds met. `J` is the middle of the certified
    bracket [J − gap/2, J + gap/2] that J* lies in."""

    def __init__(self, J: float, gap: float, iterations: int):
        self.J, self.gap, self.iterations = float(J), float(gap), int(iterations)
        super().__init__(
            f"J* did not converge in {iterations:,} relative value iterations: it lies in "
            f"[{J - gap / 2:.6g}, {J + gap / 2:.6g}], shown as {J:.6g}"
        )


def optimal_average_reward(mdp: TabularMDP, tol: float = 1e-10, max_iter: int = 200_000) -> tuple[float, np.ndarray]:
    """(J*, an optimal deterministic policy as an (S, A) 0/1 array), by relative value iteration (docs/design.md §3).
    Raises `NotConverged` (with the certified bracket) if the bounds have not met after `max_iter` sweeps.

    RVI runs on the aperiodic transform P̃ = ½(I + P), R̃ = ½R (same optimal policies, gain halved), so it
    converges on periodic chains too. For *any* h the gain is bracketed by the bounds
    min(T̃h − h) ≤ J̃* ≤ max(T̃h − h) (Puterman, Thm 8.5.5), and RVI stops when they meet; the answer is
    therefore certified whatever h was. To get there fast, every few sweeps h is replaced by the exact
    bias of the current greedy policy (one linear solve: a Howard policy-iteration step). On grids the
    greedy policy is optimal after a handful of such steps, the bounds then meet to round-off, and J*
    is exact to ~1e-15 instead of after thousands of slowly contracting sweeps. If the greedy policy is
    multichain (its bias equation is singular), the step is skipped and plain RVI carries on.
    """
    reach = mdp.reachable
    idx = np.flatnonzero(reach)
    n = len(idx)
    remap = -np.ones(mdp.n_states, dtype=np.int64)
    remap[idx] = np.arange(n)
    prob = mdp.out_prob[idx]
    nxt = remap[mdp.out_next[idx]]
    nxt[prob == 0] = 0  # padding entries (probability 0) may point anywhere
    R = mdp.R[idx]
    h = np.zeros(n)
    lo = hi = 0.0
    gap = _HOWARD_EVERY
    next_eval = gap
    for it in range(1, max_iter + 1):
        q = 0.5 * R + 0.5 * (prob * h[nxt]).sum(axis=2) + 0.5 * h[:, None]
        Th = q.max(axis=1)
        diff = Th - h
        lo, hi = diff.min(), diff.max()
        if hi - lo <= tol * max(1.0, abs(hi)):
            break
        h = Th - Th[0]
        if it == next_eval:
            h_pi = _bias(prob, nxt, R, q.argmax(axis=1))
            if h_pi is not None:
                h, gap = h_pi, _HOWARD_EVERY
            else:
                gap *= 2  # values have not spread far enough yet; back off so failed solves stay few
            next_eval = it + gap
    else:
        raise NotConverged(lo + hi, 2 * (hi - lo), max_iter)
    q = 0.5 * R + 0.5 * (prob * h[nxt]).sum(axis=2) + 0.5 * h[:, None]
    policy = np.zeros((mdp.n_states, mdp.n_actions))
    policy[idx, q.argmax(axis=1)] = 1.0
    policy[~reach, 0] = 1.0
    return float(lo + hi), policy


def gain_range(mdp: TabularMDP) -> tuple[float, float]:
    """(the least, the largest) average reward any policy earns: -J* of the negated rewards, and J*. Where they
    are equal every policy earns the same (slip 1, say): there is nothing to learn."""
    negated = copy.copy(mdp)  # the same chain with the rewards negated (RVI reads R and the outcome tables)
    negated.R = -mdp.R
    worst, _ = optimal_average_reward(negated)
    best, _ = optimal_average_reward(mdp)
    return -worst, best


_HOWARD_EVERY = 16
"""RVI sweeps between two policy-evaluation steps in `optimal_average_reward`. Value information must
first spread from the rewards (before that the greedy policy is 'stay' almost everywhere: multichain,
singular), so after a failed evaluation the gap doubles; measured: 2-4 solves on the presets and on 30×30."""


def _bias(prob, nxt, R, pol):
    """Bias h (h[0] = 0) of the deterministic policy `pol`: (I − P_pol) h + g·1 = r_pol; None if singular.
    A sparse solve (SuperLU): P_pol has at most K entries a row."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = len(pol)
    rows = np.arange(n)
    k = prob.shape[2]
    P_pol = sp.csr_matrix((prob[rows, pol].ravel(), (np.repeat(rows, k), nxt[rows, pol].ravel())), shape=(n, n))
    r = R[rows, pol]
    M = (sp.eye(n, format="csr") - P_pol).tolil()
    M[:, 0] = 1.0  # h[0] = 0, so column 0 carries the unknown gain g instead
    try:  # (an LU that says "singular", not spsolve's warning: the warning filters are shared by all threads)
        x = spla.splu(M.tocsc()).solve(r)
    except RuntimeError:
        return None
    g = x[0]
    h = x.copy()
    h[0] = 0.0
    if not np.all(np.isfinite(h)) or np.abs(h - P_pol @ h + g - r).max() > 1e-9 * max(1.0, np.abs(h).max()):
        return None  # multichain: no constant-gain solution
    return h


# -- internals ----------------------------------------------------------------------------------------
def _full(pi) -> bool:
    """Does the policy give every action positive probability (then P_π has the MDP's own graph)?"""
    return bool(np.min(pi) > 0)


def _check_pi(mdp, pi):
    pi = np.asarray(pi, dtype=np.float64)
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"pi must have shape {(mdp.n_states, mdp.n_actions)}, got {pi.shape}")
    return pi


def _stationary(mdp: TabularMDP, P_pi: np.ndarray, full_support: bool = False) -> np.ndarray:
    """Stationary law of the chain started from `mdp.initial` (its Cesàro limit), zero off the reachable set.

    Fast path: one linear solve, valid when the chain has a single closed class (every softmax policy on a
    grid, docs/design.md §2). That is checked, not assumed: every reachable state must lead to a state that d
    charges. Otherwise (several closed classes, e.g. a deterministic policy that stays put) the limit is
    computed exactly from the closed classes and the absorption probabilities (`_multichain_limit`).
    With `full_support` (π > 0 everywhere) the chain's graph is that of the MDP, whose irreducibility is
    known once per MDP, so the check is skipped when it holds.
    """
    reach = mdp.reachable
    out = np.zeros(mdp.n_states)
    out[reach] = _stationary_reach(mdp, P_pi[np.ix_(reach, reach)], full_support)
    return out


def _stationary_reach(mdp: TabularMDP, Pr: np.ndarray, full_support: bool) -> np.ndarray:
    n = Pr.shape[0]
    M = np.eye(n) - Pr.T
    M[-1, :] = 1.0
    rhs = np.zeros(n)
    rhs[-1] = 1.0
    d = None
    try:
        d = np.linalg.solve(M, rhs)
        if not np.all(np.isfinite(d)) or np.abs(Pr.T @ d - d).max() > 1e-8 or d.min() < -1e-8:
            d = None
    except np.linalg.LinAlgError:
        pass
    known_unichain = full_support and _irreducible(mdp)
    if d is None or not (known_unichain or _all_reach(Pr > 0, int(np.argmax(d)))):
        d = _multichain_limit(Pr, mdp.initial[mdp.reachable])
    d = np.clip(d, 0.0, None)
    return d / d.sum()


def _irreducible(mdp: TabularMDP) -> bool:
    """Is the reachable part of the MDP one communicating class (under the all-actions graph)? Cached."""
    cached = getattr(mdp, "_irreducible_cache", None)
    if cached is None:
        import scipy.sparse as sp
        from scipy.sparse.csgraph import connected_components

        reach = np.flatnonzero(mdp.reachable)
        remap = np.full(mdp.n_states, -1)
        remap[reach] = np.arange(len(reach))
        src = np.broadcast_to(np.arange(len(reach))[:, None, None], mdp.out_next[reach].shape)
        pos = mdp.out_prob[reach] > 0
        dst = remap[mdp.out_next[reach]]
        adj = sp.csr_matrix((np.ones(int(pos.sum())), (src[pos], dst[pos])), shape=(len(reach), len(reach)))
        cached = bool(connected_components(adj, directed=True, connection="strong")[0] == 1)
        mdp._irreducible_cache = cached
    return cached


def _all_reach(adj: np.ndarray, target: int) -> bool:
    """Can every state reach `target` along edges adj[s, s'] (breadth-first search backwards)?"""
    seen = np.zeros(len(adj), dtype=bool)
    seen[target] = True
    frontier = seen.copy()
    while frontier.any():
        new = adj[:, frontier].any(axis=1) & ~seen
        seen |= new
        frontier = new
    return bool(seen.all())


def _multichain_limit(P: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Exact Cesàro limit lim (1/T) Σ_t μ P^t of a chain with possibly several closed classes.

    Closed classes come from the transitive closure (repeated squaring of the 0/1 reachability matrix);
    the mass that μ sends into each class is μ on the class plus what the transient states pass on,
    μ_T (I − P_TT)⁻¹ P_T,C; within a class it is spread by that class's own stationary law.
    """
    n = len(mu)
    reach = ((P > 0) | np.eye(n, dtype=bool)).astype(np.float64)
    while True:  # at most ⌈log2 n⌉ + 1 squarings
        nxt = ((reach @ reach) > 0).astype(np.float64)
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    reach = reach > 0
    recurrent = ~(reach & ~reach.T).any(axis=1)  # s is recurrent iff every state it reaches leads back
    trans = np.flatnonzero(~recurrent)
    entry = np.where(recurrent, mu, 0.0)  # law of the first recurrent state visited
    if len(trans):
        visits = _solve_or_least_squares((np.eye(len(trans)) - P[np.ix_(trans, trans)]).T, mu[trans])
        entry[recurrent] += visits @ P[np.ix_(trans, np.flatnonzero(recurrent))]
    d = np.zeros(n)
    left = recurrent.copy()
    while left.any():
        s = int(np.flatnonzero(left)[0])
        cls = np.flatnonzero(reach[s] & recurrent)
        left[cls] = False
        weight = entry[cls].sum()
        if weight <= 0:
            continue
        k = len(cls)
        A = np.eye(k) - P[np.ix_(cls, cls)].T
        A[-1, :] = 1.0
        rhs = np.zeros(k)
        rhs[-1] = 1.0
        d[cls] = weight * _solve_or_least_squares(A, rhs)
    return d


def _solve_or_least_squares(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A⁻¹b, or where A is singular in floating point (a class whose moves out of a state have probabilities
    below rounding, 1 − (1 − 1e-20) = 0: saturated softmax rows) the least-squares solution, which solves the
    system to rounding just as well."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]


def _solve_values(mdp: TabularMDP, pi: np.ndarray):
    """(d, J, V, Q) with (I − P_π + 1dᵀ) V = r_π − J·1 on the reachable states (this also gives d·V = 0)."""
    pi = _check_pi(mdp, pi)
    P_pi, r_pi = policy_chain(mdp, pi)
    reach = mdp.reachable
    Pr = P_pi[np.ix_(reach, reach)]
    dr = _stationary_reach(mdp, Pr, full_support=bool(pi.min() > 0))
    d = np.zeros(mdp.n_states)
    d[reach] = dr
    J = float(dr @ r_pi[reach])
    Z = np.eye(len(dr)) - Pr + np.outer(np.ones(len(dr)), dr)
    V = np.zeros(mdp.n_states)
    try:
        V[reach] = np.linalg.solve(Z, r_pi[reach] - J)
    except np.linalg.LinAlgError:
        V[reach] = np.linalg.lstsq(Z, r_pi[reach] - J, rcond=None)[0]
    Q = mdp.R - J + (mdp.out_prob * V[mdp.out_next]).sum(axis=2)
    return d, J, V, Q
