"""The MLMC estimator lab: exact expectations (Prop. 3.1) and sampled summaries."""

import numpy as np
import pytest

from mac_core import PRESETS, TabularMDP
from mac_core.experiments import mixing
from mac_core.experiments import mlmc_lab as lab
from mac_core.learning import estimators as E
from mac_core.truth import exact


@pytest.fixture(scope="module")
def grid():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    return mdp, mixing.sharpened_logits(mdp, 2.0)


def test_prop_3_1_from_the_start_cell_exactly_and_sampled(grid):
    mdp, theta = grid
    for t_max in (16, 32, 64):  # the goal is 10 steps from S: shorter rollouts from S earn nothing
        m = lab.exact_reward_means(mdp, theta, t_max, mdp.start_state)
        assert m["paper"] == pytest.approx(m["level"], abs=1e-14)  # E[MLMC paper] = E[l^{j_max}]
        assert abs(m["reference-code"] - m["level"]) > 1e-5  # the redrawn levels over-weight corrections
        assert abs(m["level"] - m["J"]) > 1e-6  # and from S a T_max-average is itself biased
    # the sampler agrees: 10k "paper" MLMC estimates from S average to E[l^{j_max}] (within 4 standard
    # errors), which is 14 standard errors below J: the bias from S is real and the estimates show it
    m = lab.exact_reward_means(mdp, theta, 16, mdp.start_state)
    s = lab.estimator_stats(mdp, theta, "paper", 16, 10_000, np.random.default_rng(5), start=mdp.start_state)
    assert abs(s.reward_mean - m["level"]) < 4 * s.reward_se
    assert m["J"] - s.reward_mean > 10 * s.reward_se
    fixed = lab.estimator_stats(mdp, theta, "fixed", 16, 2_000, np.random.default_rng(6), start=mdp.start_state)
    assert fixed.reward_mean == m["fixed"] == 0.0  # N = 4 from S: the goal is out of reach, every estimate 0


def test_every_estimator_of_j_is_unbiased_from_stationarity_sampled(grid):
    """From d_θ each sample has the law of the first, so every level mean is J (exactly, below) and the
    sampled means of all four estimators fall within 4 standard errors of J."""
    mdp, theta = grid
    m = lab.exact_reward_means(mdp, theta, 16, "stationary")
    J = m["J"]
    for i, name in enumerate(("paper", "reference-code", "level", "fixed")):
        assert m[name] == pytest.approx(J, rel=1e-10)
        s = lab.estimator_stats(mdp, theta, name, 16, 10_000, np.random.default_rng([7, i]), start="stationary")
        assert abs(s.reward_mean - J) < 4 * s.reward_se, name
        assert J > 8 * s.reward_se  # power: an estimator stuck at 0 (as from S) would be seen


def test_sampled_summaries_agree_with_the_exact_values(grid):
    mdp, theta = grid
    J = exact.average_reward(mdp, exact.softmax(theta))
    for name in ("paper", "level", "fixed"):
        s = lab.estimator_stats(mdp, theta, name, 8, 4000, np.random.default_rng(3), start="stationary")
        assert abs(s.reward_mean - J) < 4 * s.reward_se  # unbiased from d_θ: within 4 standard errors
        # ‖mean − ∇J‖² has expectation grad_noise² (the summed variance over n); P(‖·‖ > 3·grad_noise) <= 1/9
        # by Markov's inequality on the square, far less for a sum of many coordinates
        assert s.grad_bias < 3 * s.grad_noise, (name, s.grad_bias / s.grad_noise)
        assert s.grad_variance > 0 and s.cost > 0
    paper = lab.estimator_stats(mdp, theta, "paper", 8, 4000, np.random.default_rng(4))
    var_n = E.rollout_length_variance("paper", 8)
    assert var_n == pytest.approx(4.359375)  # E[N²] - E[N]² = 14.125 - 3.125²
    assert paper.cost == pytest.approx(3.125, abs=4 * np.sqrt(var_n / 4000))  # E[N] = log2 8 + 1/8
