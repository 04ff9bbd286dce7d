"""Mixing-time experiments on grid worlds: sharpened policies, τ_mix sweeps, the bias of fixed rollouts.

Everything here is exact (powers of P_θ, linear solves), never sampled. The story it serves (docs/design.md §2):
the mixing time depends on the policy: as a softmax policy sharpens toward the shortest path, on an open grid
its chain first mixes faster, then (nearly deterministic, nearly periodic) more and more slowly; so a rollout
length tuned for one policy is wrong for another, while MLMC's random 2^j rollouts adapt.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from mac_core.model.grid import MOVES, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact
from mac_core.truth import recorder as metrics
from mac_core.truth.recorder import TAU_MAX_STATES

TAU_CAP = exact.TAU_CAP
BETA_RANGE = (0.0, 8.0)
"""The sharpness β of π_β the explorer and the lab offer (at 8 the policy is all but deterministic)."""
"""Largest t tried when computing a mixing time; slower (or periodic) chains report "not mixed"."""


# -- the policy that walks to the goal -----------------------------------------------------------------
def goal_distances(spec: GridSpec) -> np.ndarray:
    """(rows, cols) array: fewest moves from each cell to a goal, avoiding walls and traps (inf if none).

    Goal cells get 0; walls and traps get inf. Sticky cells are passable (they only slow a move down).
    """
    n_r, n_c = spec.shape
    dist = np.full((n_r, n_c), np.inf)
    queue = deque()
    for r, c in spec.find("G"):
        dist[r, c] = 0
        queue.append((r, c))
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES[1:]:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_r and 0 <= cc < n_c and dist[rr, cc] == np.inf and spec.rows[rr][cc] not in "#HG":
                dist[rr, cc] = dist[r, c] + 1
                queue.append((rr, cc))
    return dist


def greedy_actions(mdp: TabularMDP) -> np.ndarray:
    """(S,) int: for each state, the first action (in the order stay, up, down, left, right) that moves one
    step closer to the goal along a shortest path; `stay` (0) where no path exists.

    On the paper's open grids this is "down, and right along the bottom row", which is also what relative
    value iteration returns as the optimal policy there (ties broken toward the lower action index).
    """
    spec = _spec_of(mdp)
    dist = goal_distances(spec)
    n_r, n_c = spec.shape
    out = np.zeros(mdp.n_states, dtype=np.int64)
    for s, (r, c) in enumerate(mdp.coords):
        if not np.isfinite(dist[r, c]) or dist[r, c] == 0:
            continue
        for a, (dr, dc) in enumerate(MOVES[1:], start=1):
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_r and 0 <= cc < n_c and dist[rr, cc] == dist[r, c] - 1:
                out[s] = a
                break
    return out


def sharpened_logits(mdp: TabularMDP, beta: float) -> np.ndarray:
    """θ = β · 1[a = greedy action of s]: β = 0 is the uniform policy, β → ∞ the deterministic shortest path."""
    theta = np.zeros((mdp.n_states, mdp.n_actions))
    theta[np.arange(mdp.n_states), greedy_actions(mdp)] = float(beta)
    return theta


def sharpened_policy(mdp: TabularMDP, beta: float) -> np.ndarray:
    """π_β = softmax(β · 1[a = greedy action]) as an (S, A) array."""
    return exact.softmax(sharpened_logits(mdp, beta))


def shortest_path_cells(spec: GridSpec) -> list[tuple[int, int]]:
    """The cells (row, col) visited from S to a goal by following `greedy_actions` (empty if no path)."""
    dist = goal_distances(spec)
    n_r, n_c = spec.shape
    r, c = spec.start
    if not np.isfinite(dist[r, c]):
        return []
    path = [(r, c)]
    while dist[r, c] > 0:
        for dr, dc in MOVES[1:]:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_r and 0 <= cc < n_c and dist[rr, cc] == dist[r, c] - 1:
                r, c = rr, cc
                break
        path.append((r, c))
    return path


# -- sweeps --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PolicyFacts:
    """Exact mixing facts of one policy."""

    J: float
    """Average reward J(π)."""
    tau: int | None
    """τ_mix(ε) in steps, or None if the chain has not mixed by `TAU_CAP` (periodic or very slow)."""


def policy_facts(mdp: TabularMDP, pi: np.ndarray, eps: float = 0.25, cap: int = TAU_CAP) -> PolicyFacts:
    return PolicyFacts(J=exact.average_reward(mdp, pi), tau=exact.mixing_time(mdp, pi, eps=eps, cap=cap))


def beta_sweep(mdp: TabularMDP, betas, eps: float = 0.25, cap: int = TAU_CAP) -> list[PolicyFacts]:
    """`policy_facts` of the sharpened policy π_β for each β."""
    return [policy_facts(mdp, sharpened_policy(mdp, b), eps=eps, cap=cap) for b in betas]


def slip_sweep(spec: GridSpec, slips, beta: float, eps: float = 0.25, cap: int = TAU_CAP) -> list[PolicyFacts]:
    """`policy_facts` of π_β on copies of the grid with each slip probability."""
    out = []
    for p in slips:
        mdp = TabularMDP.from_grid(replace(spec, slip=float(p)))
        out.append(policy_facts(mdp, sharpened_policy(mdp, beta), eps=eps, cap=cap))
    return out


# -- why a fixed rollout length is wrong -----------------------------------------------------------------
def rollout_bias(mdp: TabularMDP, pi: np.ndarray, n_max: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(N, E[mean of the first N rewards], J) for N = 1..n_max, the chain started from `mdp.initial`.

    E[(1/N) Σ_{t<N} r_t] = (1/N) Σ_{t<N} μ₀ P_π^t r_π, computed exactly by pushing μ_t = μ₀ P_π^t forward
    one sparse step at a time (P_π has a handful of non-zeros a row). Its gap to J is the bias a
    fixed-length rollout average carries; for large N it behaves like |V(s₀)|/N, and |V(s₀)| grows with
    the mixing time — so the N that makes one policy's estimate accurate is too short for a slower one.
    """
    n_max = int(n_max)
    if n_max < 1:
        raise ValueError("n_max must be at least 1")
    P_pi, r_pi = exact.policy_chain(mdp, pi)
    J = exact.average_reward(mdp, pi)
    src, dst = np.nonzero(P_pi)
    w = P_pi[src, dst]
    mu = mdp.initial.copy()
    expected_r = np.empty(n_max)
    for t in range(n_max):
        expected_r[t] = mu @ r_pi
        mu = np.bincount(dst, weights=mu[src] * w, minlength=mdp.n_states)
    n = np.arange(1, n_max + 1)
    return n, np.cumsum(expected_r) / n, J


def occupancy_bias(mdp: TabularMDP, pi: np.ndarray, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, b_N) with b_N = max_s ‖(1/N) Σ_{t<N} P_π^t(s,·) − d_π‖_TV, at N = 1, 2, 3, 4, 6, 8, 12, … ≤ n_max.

    b_N is the worst-case bias of an N-step rollout average of *any* signal with values in [0, 1] (a reward,
    a component of a TD or policy-gradient term), over all start states: it is the quantity a fixed rollout
    length has to make small, and it decays like τ_mix/N. Sums of powers are built by doubling,
    C_{a+b} = C_a + P^a C_b, so a 30×30 grid costs a few dozen dense products, not n_max of them.
    """
    P_pi, _ = exact.policy_chain(mdp, pi)
    reach = mdp.reachable
    d = exact.stationary_distribution(mdp, pi)[reach].astype(np.float32)
    P = P_pi[np.ix_(reach, reach)].astype(np.float32)
    eye = np.eye(len(d), dtype=np.float32)
    ns = sorted({n for k in range(0, 40) for n in (2**k, 3 * 2 ** (k - 1) if k else 1) if n <= n_max})
    # binary blocks: pow_[k] = P^(2^k), csum[k] = Σ_{t<2^k} P^t
    pow_, csum = [P], [eye]
    while 2 ** len(pow_) <= n_max:
        csum.append(_drop(csum[-1] + pow_[-1] @ csum[-1]))
        pow_.append(_drop(pow_[-1] @ pow_[-1]))
    out = []
    for n in ns:
        C, Pm = None, eye
        for k in range(len(pow_) - 1, -1, -1):
            if n >> k & 1:
                block = Pm @ csum[k]
                C = block if C is None else C + block
                Pm = _drop(Pm @ pow_[k])
        out.append(0.5 * np.abs(C / n - d).sum(axis=1, dtype=np.float64).max())
    return np.array(ns), np.array(out)


def rollout_length_for(ns: np.ndarray, bias: np.ndarray, tol: float) -> int | None:
    """The smallest listed N from which the bias stays at or below `tol` (None if it never does)."""
    above = np.flatnonzero(np.asarray(bias) > tol)
    if len(above) == 0:
        return int(ns[0])
    first_ok = int(above[-1]) + 1
    return int(ns[first_ok]) if first_ok < len(ns) else None


# -- facts shown on the grid builder ----------------------------------------------------------------------
@dataclass(frozen=True)
class GridFacts:
    """What the grid builder shows live about a grid (all exact)."""

    n_states: int
    """Non-wall cells (states of the MDP)."""
    n_reachable: int
    """States the chain can reach from the start (the goal cell itself is never occupied)."""
    shortest_path: int | None
    """Fewest steps from S to a goal."""
    J_star: float
    """Optimal average reward J* (relative value iteration)."""
    J_uniform: float
    """Average reward of the uniform policy."""
    tau_uniform: int | None
    """τ_mix(1/4) of the uniform policy, or None if not mixed by `TAU_CAP` (or not computed)."""
    tv_t: np.ndarray
    """Times t of the TV curve of the uniform policy."""
    tv: np.ndarray
    """max_s ‖P^t(s,·) − d‖_TV of the uniform policy at `tv_t`."""
    mixing_computed: bool = True
    """False above `metrics.TAU_MAX_STATES` reachable states: τ_mix and the TV curve take dense matrix
    powers (over a minute on 60×60), so they are left out (`tau_uniform` None, the curve empty)."""


def grid_facts(spec: GridSpec, eps: float = 0.25, points: int = 120) -> GridFacts:
    mdp = TabularMDP.from_grid(spec)
    pi = exact.uniform_policy(mdp)
    n_reachable = int(mdp.reachable.sum())
    mixing = n_reachable <= TAU_MAX_STATES
    tau = exact.mixing_time(mdp, pi, eps=eps, cap=TAU_CAP) if mixing else None
    try:
        J_star, _ = exact.optimal_average_reward(mdp)
    except exact.NotConverged as e:  # not seen on grids up to 60×60; the middle of the certified bracket
        J_star = e.J
    if mixing:
        horizon = min(TAU_CAP, 3 * tau if tau else TAU_CAP)
        ts, tv = exact.tv_curve(mdp, pi, max(horizon, 10), points=points)
    else:
        ts, tv = np.zeros(0, dtype=np.int64), np.zeros(0)
    return GridFacts(
        n_states=mdp.n_states,
        n_reachable=n_reachable,
        shortest_path=spec.shortest_path(),
        J_star=J_star,
        J_uniform=metrics.average_reward(mdp, np.zeros(pi.shape)),
        tau_uniform=tau,
        tv_t=ts,
        tv=tv,
        mixing_computed=mixing,
    )


def _drop(M: np.ndarray) -> np.ndarray:
    """`exact.drop_tiny` at 1e-12: these float32 products fill up with denormals, which make BLAS ~80× slower
    (30×30, β = 4); what is dropped (< S·1e-12 per row) is far below any distance reported."""
    return exact.drop_tiny(M, 1e-12)


def _spec_of(mdp: TabularMDP) -> GridSpec:
    if getattr(mdp, "grid", None) is None:
        raise ValueError("this needs an MDP built from a grid (TabularMDP.from_grid)")
    return mdp.grid
