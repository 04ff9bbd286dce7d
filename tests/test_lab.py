"""The MLMC estimator lab: exact expectations (Prop. 3.1) and sampled summaries."""

import numpy as np
import pytest

from mac_core import PRESETS, TabularMDP, exact, lab, mixing


@pytest.fixture(scope="module")
def grid():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    return mdp, mixing.sharpened_logits(mdp, 2.0)


def test_prop_3_1_exactly_from_the_start_cell(grid):
    mdp, theta = grid
    for t_max in (16, 32, 64):  # the goal is 10 steps from S: shorter rollouts from S earn nothing
        m = lab.exact_reward_means(mdp, theta, t_max, mdp.start_state)
        assert m["paper"] == pytest.approx(m["level"], abs=1e-14)  # E[MLMC paper] = E[l^{j_max}]
        assert abs(m["reference-code"] - m["level"]) > 1e-5  # the redrawn levels over-weight corrections
        assert abs(m["level"] - m["J"]) > 1e-6  # and from S a T_max-average is itself biased


def test_every_estimator_of_j_is_unbiased_from_stationarity(grid):
    mdp, theta = grid
    m = lab.exact_reward_means(mdp, theta, 16, "stationary")
    for name in ("paper", "reference-code", "level", "fixed"):
        assert m[name] == pytest.approx(m["J"], rel=1e-10)


def test_sampled_summaries_agree_with_the_exact_values(grid):
    mdp, theta = grid
    J = exact.average_reward(mdp, exact.softmax(theta))
    for name in ("paper", "level", "fixed"):
        s = lab.estimator_stats(mdp, theta, name, 8, 4000, np.random.default_rng(3), start="stationary")
        assert abs(s.reward_mean - J) < 4 * s.reward_se  # unbiased from d_θ: within 4 standard errors
        assert s.grad_bias < 4 * s.grad_noise * np.sqrt(mdp.n_states * mdp.n_actions)
        assert s.grad_variance > 0 and s.cost > 0
    paper = lab.estimator_stats(mdp, theta, "paper", 8, 4000, np.random.default_rng(4))
    assert paper.cost == pytest.approx(3.125, abs=4 * np.sqrt(2.0 / 4000))  # E[N] = log2 8 + 1/8
