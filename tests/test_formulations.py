"""The three formulations (rollouts that continue, episodes, rollouts that restart at S) do what they say."""

import json

import numpy as np
import pytest

from mac_core.experiments.protocols import protocol_config, protocol_of
from mac_core.learning import kernels as K
from mac_core.learning import learner_state as S
from mac_core.learning import learners as L
from mac_core.learning import xoshiro
from mac_core.learning.config import ConfigError, LearnerConfig, TrainConfig
from mac_core.learning.estimators import cut_mlmc_weights, mlmc_weights
from mac_core.learning.trainer import Trainer, train
from mac_core.model import features as F
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP, initial_tables, outcome_tables
from mac_core.truth import exact

SIX = TabularMDP.from_grid(PRESETS["paper-6x6"])
# a goal three steps from S and a trap: episodes end often, at the goal, at the trap and on time-outs (no cell
# is beside both S and the goal or trap, so a path's states tell which steps ended an episode)
SHORT = TabularMDP.from_grid(GridSpec.from_text("S..G\n....\n.H..", slip=0.1))


def _iterate(mdp, cfg, iters, seed=0):
    """Run the readable learner one iteration at a time; yield (first state, N, state after)."""
    phi = F.features(mdp, cfg.features)
    st = S.init_state(mdp, cfg, phi, seed=seed)
    draw = xoshiro.Xoshiro256Plus(st.rng).random
    tables = (outcome_tables(mdp), initial_tables(mdp))
    for _ in range(iters):
        before = st.copy()
        L.iteration(mdp, cfg, phi, st, draw, tables)
        yield before, int(st.last_path[0]), st.last_path_len - 1, st


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 13, 16])
def test_cut_weights(n):
    w = cut_mlmc_weights(n)
    assert len(w) == n
    assert w.sum() == pytest.approx(1.0)  # a constant reward is estimated exactly
    if n > 1 and n & (n - 1) == 0:  # a full rollout of 2^J samples: the usual MLMC weights
        np.testing.assert_array_equal(w, mlmc_weights(n.bit_length() - 1, 1024))
    if n == 3:
        np.testing.assert_array_equal(w, [-1.0, 1.0, 1.0])


def test_restart_starts_every_rollout_at_s():
    cfg = LearnerConfig(rollout_start="restart", t_max=16)
    for _, first, _, _ in _iterate(SIX, cfg, 300):
        assert first == SIX.start_state


def test_continue_starts_where_the_last_rollout_ended():
    cfg = LearnerConfig(t_max=16)
    for before, first, _, _ in _iterate(SIX, cfg, 300):
        assert first == before.state


def test_restart_hides_a_far_goal_from_a_fixed_rollout():
    """On 6×6 the goal is 10 steps from S: vanilla with N = 4 restarting at S never sees a reward, so δ, g
    and h are exactly 0 forever and θ stays at the uniform policy; continuing, the same learner does move."""
    for start, moved in (("restart", False), ("continue", True)):
        cfg = LearnerConfig(method="vanilla", vanilla_rollout=4, rollout_start=start, lr_actor=0.05)
        phi = F.features(SIX, cfg.features)
        st = S.init_state(SIX, cfg, phi)
        K.run_fast(SIX, cfg, phi, st, 10**12, 20_000)  # tested equal to the readable learner
        assert st.t == 20_000
        assert bool(np.any(st.theta != 0.0)) is moved, start
        assert (st.reward_sum > 0) is moved


@pytest.mark.parametrize("method", ["mac", "vanilla"])
def test_episodes_cut_rollouts_where_they_end(method):
    L_ep = 5
    cfg = LearnerConfig(method=method, t_max=16, vanilla_rollout=4, episode_length=L_ep)
    tables = outcome_tables(SHORT)
    ends = {"goal or trap": 0, "time-out": 0}
    for before, first, n, st in _iterate(SHORT, cfg, 3_000):
        # a timed-out episode restarts at S; otherwise the rollout starts where the last ended
        assert first == (SHORT.start_state if before.episode_samples >= L_ep else before.state)
        assert 1 <= n <= L_ep
        path = st.last_path[: n + 1]
        done = [
            bool(SHORT.out_done[s, a, k])
            for s, a, k in _outcomes(SHORT, tables, path)  # which outcome each step took
        ]
        if st.episode_samples == 0:  # reached the goal or a trap, on the last step only
            assert done[-1] and not any(done[:-1])
            ends["goal or trap"] += 1
        else:
            assert not any(done)
            assert st.episode_samples <= L_ep
            if st.episode_samples == L_ep:
                ends["time-out"] += 1
    assert ends["goal or trap"] > 100 and ends["time-out"] > 100


def _outcomes(mdp, tables, path):
    """(s, a, outcome index) of each step of a path, from the states alone (whether a step ended an episode
    is unambiguous on SHORT: no cell is beside both S and the goal or the trap)."""
    out = []
    for s, s2 in zip(path[:-1], path[1:], strict=True):
        found = [
            (s, a, k)
            for a in range(mdp.n_actions)
            for k in range(tables[1][s, a])
            if mdp.out_next[s, a, k] == s2 and mdp.out_prob[s, a, k] > 0
        ]
        dones = {bool(mdp.out_done[x]) for x in found}
        assert len(dones) == 1, "ambiguous step"
        out.append(found[0])
    return out


def test_restart_lets_mac_learn_where_vanilla_cannot():
    """The reproduction's headline on 6×6, at a budget a test affords: restarting at S, MAC (T_max 16) passes
    0.9 J* within 1M samples while vanilla (N = 4) stays exactly at the uniform policy's J."""
    cfg = TrainConfig(
        map="paper-6x6",
        rollout_start="restart",
        t_max=16,
        vanilla_rollout=4,
        lr_actor=0.05,
        lr_critic=0.05,
        lr_reward=0.05,
        budget=1_000_000,
        seeds=(0, 1),
        record_points=20,
        tau_points=0,
    )
    res = train(cfg)
    j_uniform = exact.average_reward(SIX, exact.uniform_policy(SIX))
    assert np.all(res.final("mac") > 0.9 * res.j_star)
    np.testing.assert_allclose(res.final("vanilla"), j_uniform, rtol=1e-9)


def test_episode_runs_save_and_resume_bit_for_bit():
    cfg = TrainConfig(
        map="paper-6x6", episode_length=30, t_max=8, budget=60_000, seeds=(3,), record_points=20, tau_points=2
    )
    a = Trainer(cfg)
    a.advance(cfg.budget)
    b = Trainer(cfg)
    b.advance(12_345)
    c = Trainer.from_json(b.to_json())
    c.advance(cfg.budget)
    for ra, rc in zip(a.runs, c.runs, strict=True):
        np.testing.assert_array_equal(ra.state.theta, rc.state.theta)
        assert ra.state.episode_samples == rc.state.episode_samples
        for k in ra.records.columns:
            if k != "wall_time":
                assert json.dumps(ra.records.columns[k]) == json.dumps(rc.records.columns[k]), k


def test_config_fields_and_protocols():
    base = TrainConfig(map="paper-10x10")
    with pytest.raises(ConfigError, match="^rollout_start"):
        base.replace(rollout_start="sometimes")
    with pytest.raises(ConfigError, match="^episode_length"):
        base.replace(episode_length=-1)
    with pytest.raises(ConfigError, match="^lr_vanilla"):
        base.replace(lr_vanilla=-0.1)
    authors = protocol_config(base, "authors-code")
    assert (authors.optimizer, authors.mlmc_variant, authors.episode_length) == ("adagrad-mac", "reference-code", 200)
    assert authors.lr_actor == 0.005  # the paper's step size on 10×10
    assert protocol_of(authors) == "authors-code"
    assert protocol_of(base.replace(optimizer="adagrad")) == "custom"
    with pytest.raises(ConfigError, match="^protocol"):
        protocol_config(base, "mine")
    tr = Trainer(authors.replace(budget=1_000, seeds=(0,), record_points=20))
    opt = {r.method: r.cfg.adagrad for r in tr.runs}
    assert opt == {"mac": True, "vanilla": False}
    tr = Trainer(base.replace(lr_vanilla=0.2, budget=1_000, seeds=(0,), record_points=20))
    lrs = {r.method: r.cfg.step_sizes for r in tr.runs}
    assert lrs == {"mac": (0.005,) * 3, "vanilla": (0.2,) * 3}
