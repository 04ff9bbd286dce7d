"""The compiled recording metrics agree with the readable ground truth of exact.py."""

import math

import numpy as np
import pytest

from mac_core import PRESETS, GridSpec, TabularMDP, exact, metrics, mixing
from mac_core.state import features

GRIDS = ["paper-6x6", "paper-10x10", "maze", "bottleneck", "four-rooms", "frozenlake-8x8"]


@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("kind", ["tabular", "coords"])
def test_record_metrics_equal_exact(name, kind):
    mdp = TabularMDP.from_grid(PRESETS[name])
    phi = features(mdp, kind)
    rng = np.random.default_rng(7)
    for scale in (0.0, 1.0, 3.0):
        theta = scale * rng.normal(size=(mdp.n_states, mdp.n_actions))
        omega = rng.normal(size=phi.shape[1])
        J, g, crit, tau = metrics.record_metrics(mdp, theta, phi, omega, True, 10_000)
        diag = exact.diagnose(mdp, theta)
        pi = exact.softmax(theta)
        assert J == pytest.approx(diag.J, rel=1e-9, abs=1e-14)
        assert g == pytest.approx(diag.grad_norm, rel=1e-8, abs=1e-14)
        assert crit == pytest.approx(exact.critic_error(mdp, pi, phi, omega), rel=1e-8, abs=1e-12)
        expected = exact.mixing_time(mdp, pi, cap=10_000)
        assert tau == (math.inf if expected is None else expected)


def test_sharpened_policy_mixing_time_and_no_tau_unless_asked():
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    phi = features(mdp, "tabular")
    theta = mixing.sharpened_logits(mdp, 6.0)
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), True, 10_000)[3] == 846
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), True, 500)[3] == math.inf
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), False, 10_000)[3] is None


def test_walled_in_pocket_and_slip_fall_back_or_agree():
    spec = GridSpec.from_text("S.#.\n..#.\n...G\n####\n.#..", slip=0.2)
    mdp = TabularMDP.from_grid(spec)
    phi = features(mdp, "tabular")
    theta = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions))
    J, g, crit, tau = metrics.record_metrics(mdp, theta, phi, np.ones(mdp.n_states), True, 10_000)
    assert J == pytest.approx(exact.average_reward(mdp, exact.softmax(theta)), rel=1e-9)
    assert g == pytest.approx(np.linalg.norm(exact.policy_gradient(mdp, theta)), rel=1e-8)
    assert tau == exact.mixing_time(mdp, exact.softmax(theta))
