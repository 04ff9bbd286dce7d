"""Rollout lengths and the MLMC combination (paper §"Multi-level Monte Carlo Actor-Critic", Prop. 3.1).

MAC draws a level J ~ Geom(1/2) on {1, 2, ...}, rolls out N samples x_0, ..., x_{N-1} and combines them as

    l^MLMC = l^0 + 2^J (l^J - l^{J-1})   if 2^J <= T_max,      l^j = mean of the first 2^j samples,
    l^MLMC = l^0                         otherwise (N = 1),

(eq. MLMC_Gradient). Two variants of the level law (docs/design.md §4.1):

- ``paper`` (Dorfman & Levy): J ~ Geom(1/2); a level with 2^J > T_max is dropped (N = 1). Then
  E[l^MLMC] = E[l^{j_max}] exactly, j_max = floor(log2 T_max) (Prop. 3.1).
- ``reference-code`` (what the authors' code ran): J is redrawn until 2^J <= T_max, i.e. J has the law of
  Geom(1/2) conditioned on J <= j_max. The corrections are then over-weighted by 1/(1 - 2^-j_max):
  E[l^MLMC] = E[l^0] + (E[l^{j_max}] - E[l^0]) / (1 - 2^-j_max)  (see `predicted_mean`).

Both are drawn here from one uniform by inversion, so the learners consume a fixed number of uniforms.
The combination is linear in the samples: l^MLMC = Σ_i w_i x_i with the weights of `mlmc_weights`.
"""

from __future__ import annotations

import math

import numpy as np

from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

VARIANTS = ("paper", "reference-code")
"""Laws of the MLMC level J: ``paper`` (drop levels above T_max) or ``reference-code`` (redraw them)."""

ESTIMATORS = ("paper", "reference-code", "fixed", "level")
"""Estimators of `sample_estimates`: the two MLMC variants, the fixed-length average of vanilla AC, and
``level``: the plain average of 2^j_max samples (l^{j_max}, the target of Prop. 3.1)."""


# -- levels and rollout lengths ------------------------------------------------------------------------
def check_t_max(t_max) -> int:
    """T_max as an int >= 2, or a ValueError saying what is wrong."""
    if isinstance(t_max, bool) or not isinstance(t_max, (int, np.integer)) or int(t_max) < 2:
        raise ValueError(f"t_max (the MLMC maximum rollout length T_max) must be an integer >= 2, got {t_max!r}")
    return int(t_max)


def check_variant(variant) -> str:
    if variant not in VARIANTS:
        raise ValueError(f"unknown MLMC variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    return variant


def j_max(t_max: int) -> int:
    """j_max = floor(log2 T_max): the deepest level whose rollout 2^j fits in T_max (exact, integer)."""
    return check_t_max(t_max).bit_length() - 1


def max_rollout(t_max: int) -> int:
    """The longest MLMC rollout, 2^j_max <= T_max."""
    return 1 << j_max(t_max)


def level_probabilities(variant: str, t_max: int) -> np.ndarray:
    """P(J = j) for j = 1..j_max (for ``paper`` the rest, P(J > j_max) = 2^-j_max, gives N = 1)."""
    check_variant(variant)
    jm = j_max(t_max)
    p = 0.5 ** np.arange(1, jm + 1)
    return p / (1.0 - 0.5**jm) if variant == "reference-code" else p


def level_cdf(j: int, variant: str, jm: int) -> float:
    """P(J <= j) for j >= 1, in the floating-point form `sample_level` and the kernel compare with."""
    if variant == "paper":
        return 1.0 - 2.0**-j
    return (1.0 - 2.0**-j) / (1.0 - 2.0**-jm) if j < jm else 2.0  # 2.0: never exceeded by u < 1


def sample_level(u: float, variant: str, t_max: int) -> int:
    """The level J >= 1 from one uniform u in [0, 1), by inversion: J = min{j : u < P(J <= j)}.

    ``paper``: P(J = j) = 2^-j (J may exceed j_max; then `rollout_length` is 1).
    ``reference-code``: the law of J given 2^J <= T_max (the authors' redraw loop, with one uniform).
    """
    check_variant(variant)
    jm = j_max(t_max)
    J = 1
    while u >= level_cdf(J, variant, jm):  # J <= 54: 1 - 2^-54 rounds to 1 > u
        J += 1
    return J


def sample_levels(u: np.ndarray, variant: str, t_max: int) -> np.ndarray:
    """`sample_level` for an array of uniforms (same values, vectorised)."""
    check_variant(variant)
    jm = j_max(t_max)
    top = 53 if variant == "paper" else jm - 1
    thresholds = np.array([level_cdf(j, variant, jm) for j in range(1, top + 1)])
    u = np.asarray(u, dtype=np.float64)
    return 1 + (u[..., None] >= thresholds).sum(axis=-1)


def rollout_length(J: int, t_max: int) -> int:
    """N = 2^J if 2^J <= T_max, else 1 (the dropped correction of the ``paper`` variant)."""
    t_max = check_t_max(t_max)
    if J < 1:
        raise ValueError(f"the MLMC level J must be >= 1, got {J}")
    return 1 << J if J <= j_max(t_max) else 1


def expected_rollout_length(variant: str, t_max: int) -> float:
    """Exact E[N]. ``paper``: j_max + 2^-j_max (= log2 T_max + 1/T_max for powers of 2);
    ``reference-code``: j_max / (1 - 2^-j_max) (24/7 ≈ 3.43 for T_max = 8, 64/15 ≈ 4.27 for 16)."""
    check_variant(variant)
    jm = j_max(t_max)
    if variant == "paper":
        return jm + 0.5**jm  # Σ_j 2^-j 2^j + P(J > j_max) · 1
    return jm / (1.0 - 0.5**jm)


def rollout_length_variance(variant: str, t_max: int) -> float:
    """Exact Var[N] (for CLT tolerances in tests and on the MLMC page)."""
    jm = j_max(t_max)
    p = level_probabilities(variant, t_max)
    n = 2.0 ** np.arange(1, jm + 1)
    m1, m2 = float(p @ n), float(p @ n**2)
    if variant == "paper":
        m1, m2 = m1 + 0.5**jm, m2 + 0.5**jm
    return m2 - m1 * m1


def default_vanilla_rollout(t_max: int, variant: str = "reference-code") -> int:
    """Vanilla AC's fixed rollout: the largest integer strictly below MAC's E[N] for this variant, >= 1.

    This is the paper's rule ("3 for T_max = 8, 4 for 16"). It gives the same numbers for both variants at
    the paper's T_max (E[N] = 3.43 / 3.125 for 8, 4.27 / 4.06 for 16); for T_max = 2 it gives 1.
    """
    e = expected_rollout_length(variant, t_max)
    return max(1, math.ceil(e) - 1)


# -- the combination ------------------------------------------------------------------------------------
def mlmc_weights(J: int, t_max: int) -> np.ndarray:
    """Weights w (length N) with l^MLMC = Σ_i w_i x_i.

    For 2^J <= T_max: l^0 + 2^J (l^J - l^{J-1}) = x_0 + Σ_{second half} x_i - Σ_{first half} x_i, so the first
    sample's weight is 1 - 1 = 0, the rest of the first half -1, the second half +1. Otherwise [1] (l^0).
    """
    N = rollout_length(J, t_max)
    if N == 1:
        return np.ones(1)
    w = np.ones(N)
    w[: N // 2] = -1.0
    w[0] = 0.0
    return w


def cut_mlmc_weights(n: int) -> np.ndarray:
    """MLMC weights of a rollout cut short to n samples (an episode ended inside it), as the authors' code
    combines what it has: x_0 + n (mean of all n - mean of the first ⌊n/2⌋), so w_0 = 2 - n/⌊n/2⌋,
    w_i = 1 - n/⌊n/2⌋ for 0 < i < ⌊n/2⌋ and w_i = 1 after; [1] for n = 1. For n = 2^J these are exactly
    `mlmc_weights` (0, -1, ..., +1, ...)."""
    if n == 1:
        return np.ones(1)
    half = n // 2
    return np.array([(1.0 if i == 0 else 0.0) + 1.0 - (n / half if i < half else 0.0) for i in range(n)])


def fixed_weights(N: int) -> np.ndarray:
    """Weights of the plain mean of N samples (vanilla AC): 1/N each."""
    if N < 1:
        raise ValueError(f"a rollout needs at least one sample, got N = {N}")
    return np.full(N, 1.0 / N)


def mlmc_combine(x: np.ndarray, J: int, t_max: int) -> np.ndarray:
    """l^MLMC of samples x with shape (N, ...) (N = rollout_length(J, t_max))."""
    x = np.asarray(x, dtype=np.float64)
    w = mlmc_weights(J, t_max)
    if x.shape[0] != len(w):
        raise ValueError(f"level J = {J} with T_max = {t_max} needs N = {len(w)} samples, got {x.shape[0]}")
    return np.tensordot(w, x, axes=1)


def fixed_average(x: np.ndarray) -> np.ndarray:
    """The plain mean over the first axis (vanilla AC's estimate)."""
    return np.asarray(x, dtype=np.float64).mean(axis=0)


def predicted_mean(level_means: np.ndarray, variant: str, t_max: int) -> float:
    """E[l^MLMC] from the level means E[l^j], j = 0..j_max (index j), by the law of J.

    ``paper``: E[l^{j_max}] (Prop. 3.1). ``reference-code``: E[l^0] + (E[l^{j_max}] - E[l^0]) / (1 - 2^-j_max).
    Computed from the definition (Σ_j P(J=j) 2^j (E l^j - E l^{j-1})), so tests can check the closed forms.
    """
    m = np.asarray(level_means, dtype=np.float64)
    jm = j_max(t_max)
    p = level_probabilities(variant, t_max)
    corr = sum(p[j - 1] * 2.0**j * (m[j] - m[j - 1]) for j in range(1, jm + 1))
    return m[0] + corr


# -- the estimator lab: many independent estimates under a fixed policy ---------------------------------
def sample_estimates(
    mdp: TabularMDP,
    theta: np.ndarray,
    estimator: str,
    t_max: int,
    n: int,
    rng: np.random.Generator,
    vanilla_rollout: int | None = None,
    start="stationary",
) -> dict:
    """n independent estimates of ∇J(θ) and of J(θ) under the fixed policy π_θ (the MLMC estimator lab).

    Each estimate rolls out its own trajectory from `start` ("stationary": s_1 ~ d_θ; or an int state) and
    combines per-sample terms with the estimator's weights:
    - policy gradient: x_i = δ_i ∇log π(a_i|s_i) with the EXACT critic, δ_i = r_i - J + V(s_{i+1}) - V(s_i);
    - average reward: x_i = r_i.
    `estimator`: ``paper`` / ``reference-code`` (MLMC, level J), ``fixed`` (mean of `vanilla_rollout`
    samples, default `default_vanilla_rollout(t_max)`), ``level`` (mean of 2^j_max samples, l^{j_max}).

    Returns {"grad": (n, S, A), "reward": (n,), "N": (n,), "J": (n,) (0 for fixed/level)}.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose one of {', '.join(ESTIMATORS)}")
    t_max = check_t_max(t_max)
    n = int(n)
    if n < 1:
        raise ValueError("n must be >= 1")
    theta = np.asarray(theta, dtype=np.float64)
    n_s, n_a = mdp.n_states, mdp.n_actions
    diag = exact.diagnose(mdp, theta)
    pi = exact.softmax(theta)
    cum_pi = np.cumsum(pi, axis=1)
    cum_out = np.cumsum(mdp.out_prob, axis=2)
    n_out = mdp.out_prob.shape[2] - np.argmax((mdp.out_prob > 0)[:, :, ::-1], axis=2)  # past the last real outcome

    # rollout lengths and per-sample weights w[k, i]
    if estimator in VARIANTS:
        J = sample_levels(rng.random(n), estimator, t_max)
        N = np.where(J <= j_max(t_max), 2 ** np.minimum(J, 62), 1)
        n_max = int(N.max())
        i = np.arange(n_max)[None, :]
        half = (N // 2)[:, None]
        w = np.where(i < half, -1.0, 1.0)
        w[:, 0] = np.where(N > 1, 0.0, 1.0)
        w[i >= N[:, None]] = 0.0
    else:
        n_fix = max_rollout(t_max) if estimator == "level" else vanilla_rollout
        if n_fix is None:
            n_fix = default_vanilla_rollout(t_max)
        n_fix = int(n_fix)
        if n_fix < 1:
            raise ValueError("vanilla_rollout must be >= 1")
        J = np.zeros(n, dtype=np.int64)
        N = np.full(n, n_fix)
        n_max = n_fix
        w = np.full((n, n_max), 1.0 / n_fix)

    # first states
    if isinstance(start, str):
        if start != "stationary":
            raise ValueError(f"start must be 'stationary' or a state index, got {start!r}")
        s = np.minimum(np.searchsorted(np.cumsum(diag.d), rng.random(n), side="right"), n_s - 1)
    else:
        s0 = int(start)
        if not 0 <= s0 < n_s:
            raise ValueError(f"start state {s0} is not in 0..{n_s - 1}")
        s = np.full(n, s0)

    grad = np.zeros((n, n_s, n_a))
    reward = np.zeros(n)
    rows = np.arange(n)
    u = rng.random((n_max, 2, n))
    for step in range(n_max):
        a = np.minimum((u[step, 0][:, None] >= cum_pi[s]).sum(axis=1), n_a - 1)
        k = (u[step, 1][:, None] >= cum_out[s, a]).sum(axis=1)
        k = np.minimum(k, n_out[s, a] - 1)
        s_next = mdp.out_next[s, a, k]
        r = mdp.out_reward[s, a, k]
        delta = r - diag.J + diag.V[s_next] - diag.V[s]
        wk = w[:, step]
        reward += wk * r
        grad_log_pi = -pi[s]
        grad_log_pi[rows, a] += 1.0
        grad[rows, s] += (wk * delta)[:, None] * grad_log_pi
        s = s_next
    return {"grad": grad, "reward": reward, "N": N.astype(np.int64), "J": J.astype(np.int64)}


def start_law(mdp: TabularMDP, pi: np.ndarray, start) -> np.ndarray:
    """The law of the first state of a rollout: d_π for "stationary", else a point mass on state `start`."""
    if isinstance(start, str):
        return exact.stationary_distribution(mdp, pi)
    mu = np.zeros(mdp.n_states)
    mu[int(start)] = 1.0
    return mu


def level_means_of_reward(mdp: TabularMDP, theta: np.ndarray, t_max: int, start) -> np.ndarray:
    """Exact E[l^j] of the reward estimate, j = 0..j_max, for a rollout from `start` (int or "stationary").

    E[r_i] = μ P_θ^i r_θ with μ the start law; l^j averages the first 2^j rewards.
    """
    pi = exact.softmax(theta)
    P_pi, r_pi = exact.policy_chain(mdp, pi)
    mu = start_law(mdp, pi, start)
    n_max = max_rollout(t_max)
    er = np.empty(n_max)
    for i in range(n_max):
        er[i] = mu @ r_pi
        mu = mu @ P_pi
    return np.array([er[: 1 << j].mean() for j in range(j_max(t_max) + 1)])
