"""The MLMC estimator lab: bias, variance and cost of gradient estimators under a fixed policy.

For a fixed policy π_θ, many independent estimates of ∇J(θ) (with the exact critic) and of J(θ) are drawn
by `estimators.sample_estimates` in memory-bounded chunks and summarised against the exact values. The
exact expectation of the reward estimators is also computed without sampling (`exact_reward_means`),
which is where Prop. 3.1 can be seen to hold exactly for ``paper`` and to fail for ``reference-code``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mac_core.learning import estimators
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

MAX_CHUNK_FLOATS = 4_000_000
MAX_SEED = 2**31 - 1
"""The lab's seeds are 0 to this."""
"""Largest (estimates × S × A) block held in memory at once (32 MB)."""


@dataclass(frozen=True)
class EstimatorStats:
    """Summary of n independent estimates of ∇J and J by one estimator at one T_max."""

    estimator: str
    """'paper', 'reference-code', 'fixed' or 'level'."""
    t_max: int
    """T_max (for 'fixed' only the default rollout length depends on it)."""
    n: int
    """Number of estimates."""
    cost: float
    """Mean samples per estimate (rollout length N)."""
    grad_bias: float
    """‖mean of the estimates − exact ∇J‖ (includes sampling noise of size about `grad_noise`)."""
    grad_noise: float
    """sqrt(variance / n): the noise floor below which a bias cannot be seen with n estimates."""
    grad_variance: float
    """E‖ĝ − E ĝ‖², the total variance of one gradient estimate."""
    reward_mean: float
    """Mean of the reward estimates (J estimated)."""
    reward_se: float
    """Standard error of `reward_mean`."""
    reward_variance: float
    """Variance of one reward estimate."""


def estimator_stats(
    mdp: TabularMDP,
    theta: np.ndarray,
    estimator: str,
    t_max: int,
    n: int,
    rng: np.random.Generator,
    start="stationary",
    vanilla_rollout: int | None = None,
) -> EstimatorStats:
    """Draw n estimates (in chunks that fit in memory) and summarise them against the exact ∇J."""
    grad_exact = exact.policy_gradient(mdp, theta)
    chunk = max(1, MAX_CHUNK_FLOATS // (mdp.n_states * mdp.n_actions))
    sum_g = np.zeros_like(grad_exact)
    sum_g2 = sum_r = sum_r2 = sum_n = 0.0
    done = 0
    while done < n:
        k = min(chunk, n - done)
        est = estimators.sample_estimates(
            mdp, theta, estimator, t_max, k, rng, vanilla_rollout=vanilla_rollout, start=start
        )
        g = est["grad"]
        sum_g += g.sum(axis=0)
        sum_g2 += float(np.einsum("ksa,ksa->", g, g))
        sum_r += float(est["reward"].sum())
        sum_r2 += float(est["reward"] @ est["reward"])
        sum_n += float(est["N"].sum())
        done += k
    mean_g = sum_g / n
    var_g = max(sum_g2 / n - float(np.sum(mean_g * mean_g)), 0.0) * n / max(n - 1, 1)
    mean_r = sum_r / n
    var_r = max(sum_r2 / n - mean_r * mean_r, 0.0) * n / max(n - 1, 1)
    return EstimatorStats(
        estimator=estimator,
        t_max=int(t_max),
        n=n,
        cost=sum_n / n,
        grad_bias=float(np.linalg.norm(mean_g - grad_exact)),
        grad_noise=float(np.sqrt(var_g / n)),
        grad_variance=var_g,
        reward_mean=mean_r,
        reward_se=float(np.sqrt(var_r / n)),
        reward_variance=var_r,
    )


def sweep(mdp, theta, estimator_names, t_maxes, n, seed: int, start="stationary") -> dict[str, list[EstimatorStats]]:
    """`estimator_stats` for each estimator and each T_max, with one seeded stream per (estimator, T_max)."""
    out = {}
    for i, name in enumerate(estimator_names):
        out[name] = [
            estimator_stats(mdp, theta, name, t, n, np.random.default_rng([seed, i, t]), start=start) for t in t_maxes
        ]
    return out


def exact_reward_means(mdp: TabularMDP, theta: np.ndarray, t_max: int, start) -> dict[str, float]:
    """Exact expectations of the reward estimators (no sampling): E[l^MLMC] for both variants, E[l^{j_max}],
    E of the fixed-N average, and J itself. Prop. 3.1: 'paper' equals 'level' exactly."""
    means = estimators.level_means_of_reward(mdp, theta, t_max, start)
    n_fix = estimators.default_vanilla_rollout(t_max)
    pi = exact.softmax(theta)
    P_pi, r_pi = exact.policy_chain(mdp, pi)
    mu = estimators.start_law(mdp, pi, start)
    fixed = 0.0
    for _ in range(n_fix):
        fixed += mu @ r_pi / n_fix
        mu = mu @ P_pi
    return {
        "paper": float(estimators.predicted_mean(means, "paper", t_max)),
        "reference-code": float(estimators.predicted_mean(means, "reference-code", t_max)),
        "level": float(means[-1]),
        "fixed": float(fixed),
        "J": exact.average_reward(mdp, pi),
    }


def t_max_range(t_top: int) -> list[int]:
    """The T_max values the lab sweeps: the powers of two from 2 to `t_top`."""
    return [2**k for k in range(1, int(np.log2(t_top)) + 1)]


def comparison(mdp: TabularMDP, theta: np.ndarray, t_top: int, n: int, seed: int, start="stationary"):
    """What the MLMC lab page shows for one policy: (`sweep` of the four estimators over `t_max_range(t_top)`,
    {T_max: `exact_reward_means`}). The page and the lessons call this one function."""
    t_maxes = t_max_range(t_top)
    stats = sweep(mdp, theta, estimators.ESTIMATORS, t_maxes, n, seed, start=start)
    return stats, {t: exact_reward_means(mdp, theta, t, start) for t in t_maxes}
