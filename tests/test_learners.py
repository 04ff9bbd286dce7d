"""The readable reference (`learners.py`): config, features, hand-worked iterations, randomness, save/resume."""

import dataclasses
import json
import math

import numpy as np
import pytest
from small_mdps import two_state

from mac_core.learning import estimators as E
from mac_core.learning import learner_state as S
from mac_core.learning import learners as L
from mac_core.learning import xoshiro
from mac_core.learning.config import ConfigError, LearnerConfig, TrainConfig
from mac_core.model import features as F
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP, outcome_tables


def _mdp6():
    return TabularMDP.from_grid(PRESETS["paper-6x6"])


# -- config ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw, word",
    [
        ({"method": "ppo"}, "method"),
        ({"t_max": 1}, "t_max"),
        ({"t_max": 8.0}, "t_max"),
        ({"mlmc_variant": "x"}, "mlmc_variant"),
        ({"vanilla_rollout": -1}, "vanilla_rollout"),
        ({"t_max": 12}, "t_max"),
        ({"optimizer": "adagrad", "schedule": "theory"}, "optimizer"),
        ({"lr_vanilla": -1.0}, "lr_vanilla"),
        ({"rollout_start": "x"}, "rollout_start"),
        ({"episode_length": -1}, "episode_length"),
        ({"adagrad_eps": 0.0}, "adagrad_eps"),
        ({"lr_actor": 0.0}, "lr_actor"),
        ({"lr_critic": -1.0}, "lr_critic"),
        ({"lr_reward": float("nan")}, "lr_reward"),
        ({"schedule": "cosine"}, "schedule"),
        ({"optimizer": "adam"}, "optimizer"),
        ({"features": "rbf"}, "features"),
        ({"critic_radius": 0}, "critic_radius"),
        ({"nu": 1.0}, "nu"),
        ({"sigma": 0.0}, "sigma"),
    ],
)
def test_config_is_validated(kw, word):
    with pytest.raises(ConfigError) as e:
        LearnerConfig(**kw)
    assert str(e.value).startswith(word + ":")


def test_one_config_every_learner_field_once_with_help():
    """TrainConfig is LearnerConfig's fields (declared once, with their defaults) plus the experiment's."""
    learner = {f.name: f.default for f in dataclasses.fields(LearnerConfig)}
    train = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    assert set(learner) < set(train)
    assert {k: v for k, v in train.items() if k in learner and v != learner[k]} == {"method": "both"}
    for name in train:
        assert len(TrainConfig.help(name)) > 10, name
    assert "both" in TrainConfig.help("method") and "both" not in LearnerConfig.help("method")
    cfg = TrainConfig(critic_radius=5.0, nu=0.4, sigma=0.6, adagrad_eps=1e-8, lr_vanilla=0.02)
    assert cfg.learner("vanilla") == LearnerConfig(
        method="vanilla", critic_radius=5.0, nu=0.4, sigma=0.6, adagrad_eps=1e-8, lr_vanilla=0.02
    )


def test_options_that_depend_on_the_method():
    mac, van = (
        LearnerConfig(optimizer="adagrad-mac", lr_vanilla=0.3),
        LearnerConfig(method="vanilla", optimizer="adagrad-mac", lr_vanilla=0.3),
    )
    assert mac.adagrad and not van.adagrad
    assert mac.step_sizes == (0.005, 0.005, 0.005) and van.step_sizes == (0.3, 0.3, 0.3)
    assert LearnerConfig(t_max=8).rollout == 3 and LearnerConfig(t_max=16).rollout == 4
    assert LearnerConfig(vanilla_rollout=7).rollout == 7


def test_paper_presets_and_sizes():
    c = LearnerConfig.paper("paper-10x10")
    assert (c.t_max, c.rollout, c.lr_actor, c.lr_critic, c.lr_reward) == (16, 4, 0.005, 0.005, 0.005)
    assert S.max_rollout_length(c) == 16 and S.max_rollout_length(dataclasses.replace(c, method="vanilla")) == 4
    assert S.histogram_size(LearnerConfig(t_max=8, vanilla_rollout=20)) == 21


# -- features ----------------------------------------------------------------------------------------------
def test_features():
    mdp = _mdp6()
    np.testing.assert_array_equal(F.features(mdp, "tabular"), np.eye(36))
    phi = F.features(mdp, "coords")
    assert phi.shape == (36, 3)
    assert np.linalg.norm(phi, axis=1).max() <= 1 + 1e-12
    np.testing.assert_allclose(phi[mdp.start_state], [0, 0, 1 / math.sqrt(3)])
    np.testing.assert_allclose(phi[-1], [1, 1, 1] / np.sqrt(3))
    line = TabularMDP.from_grid(GridSpec.from_text("S.G"))
    # a 1-wide grid: the row coordinate is 0 (not 0/0), the column runs 0, ½, 1; every row has the bias 1/√3
    np.testing.assert_allclose(F.features(line, "coords"), [[0, 0, 1], [0, 0.5, 1], [0, 1, 1]] / np.sqrt(3), atol=1e-15)
    bare = TabularMDP(np.ones((2, 1, 2)) / 2, np.zeros((2, 1)), [1.0, 0.0])
    with pytest.raises(ValueError, match="coords"):
        F.features(bare, "coords")


@pytest.mark.parametrize("n", [1, 2, 7, 3600])
def test_one_hot_features_are_the_identity_in_2n_numbers(n):
    phi = F.one_hot(n)
    assert phi.shape == (n, n) and not phi.flags.writeable
    assert phi.strides == (-8, 8)  # row s + 1 starts one number before row s: 2n - 1 numbers in all
    rows = [0, n // 2, n - 1]
    for s in rows:  # each row is e_s (the whole matrix only where it is small)
        np.testing.assert_array_equal(phi[s], np.eye(n)[s] if n < 100 else np.eye(1, n, s)[0])
    assert F.is_one_hot(phi) and F.is_one_hot(np.eye(n))
    assert not F.is_one_hot(np.ones((n, 3)))
    if n > 1:
        assert not F.is_one_hot(np.eye(n)[::-1]) and not F.is_one_hot(2 * np.eye(n))


# -- hand-worked iterations ----------------------------------------------------------------------------------
def test_one_vanilla_step_by_hand():
    mdp = two_state()
    cfg = LearnerConfig(method="vanilla", vanilla_rollout=1, lr_actor=0.1, lr_critic=0.2, lr_reward=0.3)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    # u = 0.7 >= π(0|s) = 0.5: action 1 (move), reward 1, next state 1; δ = 1 - 0 + ω(1) - ω(0) = 1
    assert L.run(mdp, cfg, phi, st, 10, 10, uniforms=[0.7, 0.0]) == 1  # then the numbers run out
    assert st.t == 1 and st.samples == 1 and st.state == 1
    assert st.eta == pytest.approx(0.3)  # η + γ (r - η)
    np.testing.assert_allclose(st.omega, [0.2, 0.0])  # ω + β δ φ(s_0)
    np.testing.assert_allclose(st.theta, [[-0.05, 0.05], [0.0, 0.0]])  # θ + α δ (e_1 - π)
    assert st.last_path[: st.last_path_len].tolist() == [0, 1]
    assert st.visits.tolist() == [1, 0] and st.rollout_counts[1] == 1 and st.reward_sum == 1.0
    assert st.h_sq_sum == 0.0  # Σ‖h‖² is kept only for the 'theory' schedule


def _cycle():
    """One action; 0 -> 1 pays 1, 1 -> 0 pays 0: the rewards of a rollout from 0 are 1, 0, 1, 0, ..."""
    P = np.zeros((2, 1, 2))
    P[0, 0, 1] = P[1, 0, 0] = 1.0
    return TabularMDP(P, np.array([[1.0], [0.0]]), [1.0, 0.0])


@pytest.mark.parametrize("u_level, J, f", [(0.1, 1, 0.0), (0.6, 2, 1.0), (0.9, 3, 1.0)])
def test_mlmc_reward_tracking_by_hand(u_level, J, f):
    # rewards 1,0,1,0,...; weights (0, 1), (0, -1, 1, 1), (0, -1, -1, -1, 1, 1, 1, 1): f = 0, 1, 1 (η_0 = 0),
    # as l^0 + 2^J (l^J - l^{J-1}) = 1 + 2 (1/2 - 1), 1 + 4 (1/2 - 1/2), 1 + 8 (1/2 - 1/2)
    mdp = _cycle()
    cfg = LearnerConfig(t_max=8, mlmc_variant="reference-code", lr_reward=0.5)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    assert E.sample_level(u_level, "reference-code", 8) == J
    u = iter(np.concatenate([[u_level], np.full(2 * 2**J + 1, 0.5)]))
    assert L.run(mdp, cfg, phi, st, 100, 1, uniforms=u) == 1
    assert len(list(u)) == 1  # 1 + 2 · 2^J uniforms taken
    assert st.samples == 2**J and st.rollout_counts[2**J] == 1
    assert st.eta == pytest.approx(0.5 * f)
    np.testing.assert_array_equal(st.theta, 0.0)  # one action: ∇ log π = 0


def test_paper_variant_drops_levels_above_t_max():
    mdp = _cycle()
    cfg = LearnerConfig(t_max=4, mlmc_variant="paper", lr_reward=0.5)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    u = iter([0.9, 0.5, 0.5, 0.5])  # J = 4 > j_max = 2: N = 1, l = l^0 = r_1 = 1
    assert L.run(mdp, cfg, phi, st, 100, 1, uniforms=u) == 1 and len(list(u)) == 1
    assert st.samples == 1 and st.eta == pytest.approx(0.5)


def test_projection_keeps_the_critic_in_the_ball():
    mdp = _mdp6()
    cfg = LearnerConfig(critic_radius=0.01, lr_critic=1.0, lr_actor=0.1, lr_reward=0.1)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    L.run(mdp, cfg, phi, st, 10**9, 2000)
    assert st.t == 2000 and np.linalg.norm(st.omega) <= 0.01 * (1 + 1e-12)


# -- randomness, budgets, save/resume -----------------------------------------------------------------------
def test_budgets_and_consumption():
    mdp = _mdp6()
    cfg = LearnerConfig(t_max=8)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi, seed=1)
    assert L.run(mdp, cfg, phi, st, 100, 10**9) == st.t
    assert 100 <= st.samples < 100 + 8  # atomic iterations overshoot by < N
    # 1 uniform per level, 2 per step: the stream moved by exactly that many draws
    again = S.init_state(mdp, cfg, phi, seed=1)
    xoshiro.uniforms(again.rng, st.t + 2 * st.samples)
    np.testing.assert_array_equal(st.rng, again.rng)
    t = st.t
    assert L.run(mdp, cfg, phi, st, 10**9, 7) == 7 and st.t == t + 7
    van = LearnerConfig(method="vanilla", vanilla_rollout=3)
    st3 = S.init_state(mdp, van, phi)
    assert L.run(mdp, van, phi, st3, 10**9, 10) == 10 and st3.samples == 30


def test_chunking_does_not_change_the_run_and_json_resume_is_exact():
    mdp = TabularMDP.from_grid(PRESETS["bottleneck"])
    cfg = LearnerConfig(optimizer="adagrad", t_max=16)
    phi = F.features(mdp, "tabular")
    whole = S.init_state(mdp, cfg, phi, seed=2)
    L.run(mdp, cfg, phi, whole, 10**9, 1500)
    part = S.init_state(mdp, cfg, phi, seed=2)
    for n in (1, 10, 300, 689):
        L.run(mdp, cfg, phi, part, 10**9, n)
    saved = json.dumps(part.to_dict())
    part = S.LearnerState.from_dict(json.loads(saved))
    L.run(mdp, cfg, phi, part, 10**9, 500)
    for f in dataclasses.fields(S.LearnerState):
        a, b = getattr(whole, f.name), getattr(part, f.name)
        assert np.array_equal(a, b), f.name


def test_divergence_sets_status_and_keeps_the_state_finite():
    mdp = _mdp6()
    cfg = LearnerConfig(lr_actor=1e3, lr_critic=1e3, lr_reward=1e3)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi, seed=3)
    L.run(mdp, cfg, phi, st, 10**9, 10**9)
    assert st.status in (S.STATUS_NONFINITE, S.STATUS_EXPLODED)
    assert st.t < 1000
    for x in (st.theta, st.omega, st.eta, st.actor_accum, st.critic_accum, st.h_sq_sum, st.reward_sum):
        assert np.all(np.isfinite(x))
    assert max(np.abs(st.theta).max(), np.abs(st.omega).max(), abs(st.eta)) <= S.EXPLODE
    t = st.t
    assert L.run(mdp, cfg, phi, st, 10**9, 10**9) == 0  # a stopped run stays stopped
    assert st.t == t
    json.dumps(st.to_dict())


def test_learning_signal_in_a_short_reference_run():
    """A few thousand iterations of the reference on a 3×3 grid already beat the uniform policy clearly."""
    from mac_core.truth import exact

    mdp = TabularMDP.from_grid(GridSpec.from_text("S..\n...\n..G"))
    cfg = LearnerConfig(t_max=4, lr_actor=0.1, lr_critic=0.1, lr_reward=0.1, mlmc_variant="reference-code")
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    L.run(mdp, cfg, phi, st, 20_000, 10**9)
    j0 = exact.average_reward(mdp, exact.uniform_policy(mdp))
    j = exact.average_reward(mdp, exact.softmax(st.theta))
    assert j > 3 * j0
    assert 0.5 * j < st.eta < 1.5 * j  # η tracks J


def test_outcome_draw_never_picks_a_zero_probability_entry():
    P = np.zeros((2, 1, 2))
    P[0, 0] = [0.3, 0.7]
    P[1, 0, 0] = 1.0
    R = np.array([[0.7], [0.0]])
    # outcome rows with a zero-probability entry in the middle and padding at the end
    prob = np.array([[[0.3, 0.0, 0.7, 0.0]], [[1.0, 0.0, 0.0, 0.0]]])
    nxt = np.array([[[0, 1, 1, 1]], [[0, 0, 0, 0]]])
    rew = np.array([[[0.0, 5.0, 1.0, 9.0]], [[0.0, 0.0, 0.0, 0.0]]])
    mdp = TabularMDP(P, R, [1.0, 0.0], outcomes=(prob, nxt, rew))
    tables = outcome_tables(mdp)
    assert tables[1].tolist() == [[3], [1]]
    assert L.env_step(mdp, tables, 0, 0, 0.29) == (0, 0.0, False)
    assert L.env_step(mdp, tables, 0, 0, 0.3) == (1, 1.0, False)
    assert L.env_step(mdp, tables, 0, 0, 1 - 2**-53) == (1, 1.0, False)
