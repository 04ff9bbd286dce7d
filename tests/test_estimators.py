"""Levels, rollout lengths and the MLMC combination: closed forms, inversion, CLT checks, Prop. 3.1."""

import math

import numpy as np
import pytest

from mac_core.learning import estimators as E
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

Z = 5.0  # CLT tolerance in standard errors (seeded, so a pass is a pass; 5 SE keeps it meaningful)


# -- closed forms ------------------------------------------------------------------------------------------
def test_expected_rollout_length_closed_forms():
    assert E.expected_rollout_length("paper", 8) == pytest.approx(math.log2(8) + 1 / 8)
    assert E.expected_rollout_length("paper", 16) == pytest.approx(4 + 1 / 16)
    assert E.expected_rollout_length("reference-code", 8) == pytest.approx(24 / 7)
    assert E.expected_rollout_length("reference-code", 16) == pytest.approx(64 / 15)
    # not a power of two: j_max = floor(log2 10) = 3
    assert E.expected_rollout_length("paper", 10) == pytest.approx(3 + 1 / 8)
    assert E.expected_rollout_length("reference-code", 10) == pytest.approx(24 / 7)
    # from the law of J, term by term
    for variant in E.VARIANTS:
        for t_max in (2, 3, 8, 16, 100):
            p = E.level_probabilities(variant, t_max)
            n = 2.0 ** np.arange(1, len(p) + 1)
            tail = 1.0 - p.sum()
            assert p @ n + tail == pytest.approx(E.expected_rollout_length(variant, t_max))
            var = p @ n**2 + tail - (p @ n + tail) ** 2
            assert E.rollout_length_variance(variant, t_max) == pytest.approx(var)


@pytest.mark.parametrize("bad", [1, 0, -4, 2.5, "8", True, None])
def test_t_max_is_validated(bad):
    with pytest.raises(ValueError, match="t_max"):
        E.expected_rollout_length("paper", bad)


def test_unknown_variant():
    with pytest.raises(ValueError, match="variant"):
        E.sample_level(0.3, "dorfman", 8)


def test_default_vanilla_rollout_matches_the_paper():
    for variant in E.VARIANTS:
        assert E.default_vanilla_rollout(8, variant) == 3
        assert E.default_vanilla_rollout(16, variant) == 4
        assert E.default_vanilla_rollout(2, variant) == 1  # E[N] = 1.5 / 2.0: strictly below
    assert E.default_vanilla_rollout(8) == 3
    for t_max in range(2, 70):
        v = E.default_vanilla_rollout(t_max)
        assert 1 <= v < E.expected_rollout_length("reference-code", t_max) <= v + 1


# -- inversion ---------------------------------------------------------------------------------------------
def test_sample_level_by_inversion_hand_values():
    # paper: P(J <= j) = 1 - 2^-j
    assert [E.sample_level(u, "paper", 8) for u in (0.0, 0.49, 0.5, 0.74, 0.75, 0.875, 0.9375)] == [1, 1, 2, 2, 3, 4, 5]
    assert E.sample_level(1 - 2**-53, "paper", 8) == 54  # 1 - 2^-54 rounds to 1
    # reference-code, T_max 8: P(J <= 1) = (1/2)/(7/8) = 4/7, P(J <= 2) = 6/7, J <= 3 always
    assert [E.sample_level(u, "reference-code", 8) for u in (0.0, 0.57, 0.5715, 0.857, 0.858, 1 - 2**-53)] == [
        1,
        1,
        2,
        2,
        3,
        3,
    ]
    assert E.rollout_length(3, 8) == 8 and E.rollout_length(4, 8) == 1 and E.rollout_length(3, 15) == 8
    with pytest.raises(ValueError):
        E.rollout_length(0, 8)


def test_vectorised_levels_equal_scalar_levels():
    u = np.concatenate([np.random.default_rng(1).random(2000), [0.0, 0.5, 4 / 7, 6 / 7, 1 - 2**-53]])
    for variant in E.VARIANTS:
        for t_max in (2, 8, 16, 24):
            vec = E.sample_levels(u, variant, t_max)
            assert vec.tolist() == [E.sample_level(x, variant, t_max) for x in u]


@pytest.mark.parametrize("variant", E.VARIANTS)
def test_level_distribution(variant):
    t_max, n = 16, 400_000
    J = E.sample_levels(np.random.default_rng(2).random(n), variant, t_max)
    p = E.level_probabilities(variant, t_max)
    for j, pj in enumerate(p, start=1):
        freq = np.mean(J == j)
        assert abs(freq - pj) < Z * math.sqrt(pj * (1 - pj) / n), j
    tail = np.mean(J > E.j_max(t_max))
    assert tail == 0.0 if variant == "reference-code" else abs(tail - 1 / 16) < Z * math.sqrt(1 / 16 * 15 / 16 / n)


@pytest.mark.parametrize("t_max", [8, 16])
def test_mean_rollout_length_clt(t_max):
    n = 200_000
    u = np.random.default_rng(3).random(n)
    means = {}
    for variant in E.VARIANTS:
        N = np.array([E.rollout_length(j, t_max) for j in E.sample_levels(u, variant, t_max)])
        se = math.sqrt(E.rollout_length_variance(variant, t_max) / n)
        assert abs(N.mean() - E.expected_rollout_length(variant, t_max)) < Z * se
        means[variant] = (N.mean(), se)
    # not vacuous: the two variants' means are told apart
    gap = E.expected_rollout_length("reference-code", t_max) - E.expected_rollout_length("paper", t_max)
    assert gap > 4 * Z * max(se for _, se in means.values())


# -- the combination ---------------------------------------------------------------------------------------
def test_mlmc_weights_equal_the_definition():
    x_all = np.random.default_rng(4).normal(size=(16, 3))
    for t_max in (2, 8, 16, 20):
        for J in range(1, 7):
            N = E.rollout_length(J, t_max)
            x = x_all[:N]
            if 2**J <= t_max:
                want = x[0] + 2**J * (x[: 2**J].mean(axis=0) - x[: 2 ** (J - 1)].mean(axis=0))
            else:
                want = x[0]
            np.testing.assert_allclose(E.mlmc_combine(x, J, t_max), want, rtol=0, atol=1e-12)
    w = E.mlmc_weights(3, 8)
    assert w.tolist() == [0, -1, -1, -1, 1, 1, 1, 1]
    assert E.mlmc_weights(1, 8).tolist() == [0, 1]
    assert E.mlmc_weights(4, 8).tolist() == [1]
    np.testing.assert_allclose(E.fixed_average(x_all[:3]), x_all[:3].mean(axis=0))
    with pytest.raises(ValueError, match="needs N"):
        E.mlmc_combine(x_all[:3], 2, 8)


def test_predicted_mean_closed_forms():
    m = np.array([0.1, 0.3, 0.45, 0.52])  # E[l^j], j = 0..3 (T_max = 8)
    assert E.predicted_mean(m, "paper", 8) == pytest.approx(m[3])
    assert E.predicted_mean(m, "reference-code", 8) == pytest.approx(m[0] + (m[3] - m[0]) / (1 - 1 / 8))


# -- Prop. 3.1 on a slowly mixing chain ----------------------------------------------------------------------
def _slow_chain():
    """A 1×5 corridor, goal right (reward 1, back to the start, far left); a policy that prefers "right".

    Rolled out from the cell next to the goal, the first reward is likely and the next few are not: the
    level means E[l^j] fall steeply with j, which is what makes the reference-code bias visible."""
    mdp = TabularMDP.from_grid(GridSpec.from_text("S...G"))
    theta = np.zeros((mdp.n_states, mdp.n_actions))
    theta[:, 4] = 2.0
    return mdp, theta


def test_prop_3_1_paper_is_unbiased_for_level_jmax_and_reference_code_is_biased():
    mdp, theta = _slow_chain()
    t_max, n, start = 8, 300_000, mdp.n_states - 2  # the cell next to the goal (the goal cell itself is the last state)
    m = E.level_means_of_reward(mdp, theta, t_max, start)
    target = m[-1]
    rng = np.random.default_rng(5)
    out = {}
    for est in ("paper", "reference-code", "level"):
        x = E.sample_estimates(mdp, theta, est, t_max, n, rng, start=start)["reward"]
        out[est] = (x.mean(), x.std(ddof=1) / math.sqrt(n))
    mean, se = out["paper"]
    assert abs(mean - target) < Z * se  # E[l^MLMC] = E[l^{j_max}]
    mean, se = out["level"]
    assert abs(mean - target) < Z * se
    biased = E.predicted_mean(m, "reference-code", t_max)
    mean, se = out["reference-code"]
    assert abs(mean - biased) < Z * se  # corrections over-weighted by 1/(1 - 2^-j_max)
    # not vacuous: the start is far from stationary, so the levels differ and the bias is visible
    assert abs(biased - target) > 3 * Z * se
    assert abs(m[0] - target) > 0.05


def test_gradient_estimates_are_unbiased_from_stationarity():
    mdp = TabularMDP.from_grid(GridSpec.from_text("S..\n.#.\n..G", slip=0.1))
    theta = np.random.default_rng(6).normal(scale=0.5, size=(mdp.n_states, mdp.n_actions))
    grad = exact.policy_gradient(mdp, theta)
    n = 40_000
    for est in ("paper", "reference-code", "fixed", "level"):
        out = E.sample_estimates(mdp, theta, est, 8, n, np.random.default_rng(7), start="stationary")
        g = out["grad"]
        assert g.shape == (n, mdp.n_states, mdp.n_actions)
        se = g.std(axis=0, ddof=1) / math.sqrt(n)
        live = se > 0
        z = np.abs(g.mean(axis=0) - grad)[live] / se[live]
        assert z.max() < Z, (est, z.max())
        np.testing.assert_allclose(g.mean(axis=0)[~live], grad[~live], atol=1e-12)
        J = exact.average_reward(mdp, exact.softmax(theta))
        r = out["reward"]
        assert abs(r.mean() - J) < Z * r.std(ddof=1) / math.sqrt(n)
        assert np.linalg.norm(grad) > 3 * np.sqrt((se**2).sum())  # the test has power: signal above the noise


def test_sample_estimates_shapes_and_lengths():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    theta = np.zeros((mdp.n_states, mdp.n_actions))
    rng = np.random.default_rng(8)
    out = E.sample_estimates(mdp, theta, "fixed", 16, 50, rng, vanilla_rollout=5, start=0)
    assert out["N"].tolist() == [5] * 50 and out["J"].tolist() == [0] * 50
    out = E.sample_estimates(mdp, theta, "level", 16, 50, rng)
    assert out["N"].tolist() == [16] * 50
    out = E.sample_estimates(mdp, theta, "paper", 16, 500, rng)
    assert set(out["N"].tolist()) <= {1, 2, 4, 8, 16}
    assert all(n == E.rollout_length(j, 16) for n, j in zip(out["N"], out["J"], strict=True))
    with pytest.raises(ValueError, match="estimator"):
        E.sample_estimates(mdp, theta, "mlmc", 16, 5, rng)
    with pytest.raises(ValueError, match="start"):
        E.sample_estimates(mdp, theta, "paper", 16, 5, rng, start="uniform")
