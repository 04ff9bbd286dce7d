"""The compiled kernel equals the reference on the same uniforms; it learns; it stops cleanly on divergence."""

import dataclasses

import numpy as np
import pytest

from mac_core import exact
from mac_core import kernels as K
from mac_core import learners as L
from mac_core.grid import PRESETS, GridSpec
from mac_core.mdp import TabularMDP

# slip, walls, traps and sticky cells in one small map (stochastic outcome rows with several entries)
MIXED = GridSpec.from_text("S..#.\n.H.~.\n.#...\n...~G", slip=0.2, trap_reward=-0.5, stick=0.6)

CONFIGS = [
    L.LearnerConfig(),
    L.LearnerConfig(method="vanilla"),
    L.LearnerConfig(mlmc_variant="paper", schedule="theory"),
    L.LearnerConfig(optimizer="adagrad", features="coords", t_max=16),
    L.LearnerConfig(method="vanilla", vanilla_rollout=5, schedule="theory", optimizer="adagrad"),
    L.LearnerConfig(
        mlmc_variant="paper", features="coords", schedule="theory", lr_actor=0.5, lr_critic=0.5, lr_reward=0.5
    ),
    L.LearnerConfig(t_max=12, optimizer="adagrad", lr_actor=0.3, lr_critic=0.3),
    L.LearnerConfig(critic_radius=0.05, lr_critic=0.5),  # the projection binds
    L.LearnerConfig(critic_radius=0.05, lr_critic=0.5, features="coords", method="vanilla"),
    # the three formulations: every rollout from the start; episodes cut at the goal / a trap / a time-out
    L.LearnerConfig(rollout_start="restart", t_max=16),
    L.LearnerConfig(rollout_start="restart", method="vanilla", vanilla_rollout=6),
    L.LearnerConfig(episode_length=7, t_max=16, mlmc_variant="paper"),
    L.LearnerConfig(episode_length=5, method="vanilla", vanilla_rollout=4, optimizer="adagrad"),
    L.LearnerConfig(episode_length=3, rollout_start="restart", t_max=8, features="coords"),
]


def _label(cfg):
    return (
        f"{cfg.method}-{cfg.mlmc_variant}-{cfg.schedule}-{cfg.optimizer}-{cfg.features}-R{cfg.critic_radius}"
        f"-{cfg.rollout_start}-L{cfg.episode_length}"
    )


def _assert_same(a: L.LearnerState, b: L.LearnerState):
    """Bit for bit (stricter than the issue's 1e-12): the reference fixes the floating-point order."""
    for name in ("theta", "omega", "actor_accum", "critic_accum"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("eta", "h_sq_sum", "reward_sum"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("state", "t", "samples", "last_path_len", "status", "episode_samples"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("visits", "rollout_counts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.last_path[: a.last_path_len], b.last_path[: b.last_path_len])


def _both(mdp, cfg, iters, seed, chunks=None):
    phi = L.features(mdp, cfg.features)
    ref, fast = L.init_state(mdp, cfg, phi), L.init_state(mdp, cfg, phi)
    u = np.random.default_rng(seed).random(iters * L.uniforms_needed(cfg) + 7)
    p_ref = L.run(mdp, cfg, phi, ref, u, 0, 10**12, iters)
    p_fast = 0
    for n in chunks or [iters]:
        p_fast = K.run_fast(mdp, cfg, phi, fast, u, p_fast, 10**12, n)
    assert p_ref == p_fast
    return ref, fast


@pytest.mark.parametrize("grid", ["paper-6x6", "mixed"])
@pytest.mark.parametrize("cfg", CONFIGS, ids=_label)
def test_fast_equals_reference(grid, cfg):
    mdp = TabularMDP.from_grid(MIXED if grid == "mixed" else PRESETS[grid])
    ref, fast = _both(mdp, cfg, 1500, seed=11)
    _assert_same(ref, fast)
    assert ref.status == 0 and ref.t == 1500


def test_fast_equals_reference_on_gymnasium_frozenlake():
    gym = pytest.importorskip("gymnasium")
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", is_slippery=True))
    cfg = L.LearnerConfig(lr_actor=0.2, lr_critic=0.2, lr_reward=0.2)
    ref, fast = _both(mdp, cfg, 1500, seed=12)
    _assert_same(ref, fast)


def test_fast_in_chunks_equals_reference_and_respects_the_budget():
    mdp = TabularMDP.from_grid(MIXED)
    cfg = L.LearnerConfig(t_max=16, optimizer="adagrad")
    ref, fast = _both(mdp, cfg, 1200, seed=13, chunks=[1, 2, 97, 600, 500])
    _assert_same(ref, fast)
    phi = L.features(mdp, cfg.features)
    st = L.init_state(mdp, cfg, phi)
    u = np.random.default_rng(0).random(10_000)
    pos = K.run_fast(mdp, cfg, phi, st, u, 0, 500, 10**9)
    assert 500 <= st.samples < 516 and pos == st.t + 2 * st.samples
    pos2 = K.run_fast(mdp, cfg, phi, st, u, len(u) - 32, 10**9, 10**9)  # 32 < 33 uniforms needed
    assert pos2 == len(u) - 32


@pytest.mark.parametrize("features", ["tabular", "coords"])
def test_divergence_stops_both_paths_identically(features):
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    cfg = L.LearnerConfig(lr_actor=1e3, lr_critic=1e3, lr_reward=1e3, features=features)
    ref, fast = _both(mdp, cfg, 5000, seed=14)
    _assert_same(ref, fast)
    assert fast.status in (L.STATUS_NONFINITE, L.STATUS_EXPLODED) and fast.t < 5000
    for st in (ref, fast):
        assert np.isfinite(st.theta).all() and np.isfinite(st.omega).all() and np.isfinite(st.eta)


@pytest.mark.parametrize("method", ["mac", "vanilla"])
def test_learns_paper_6x6(method):
    """paper-6x6, lr 0.01, T_max 8, constant SGD, reference-code levels (vanilla rollout 3): >= 0.9 J*
    within 2M samples. Measured (5 seeds each): 0.9 J* first reached at 1.2-1.3M samples, 0.98 at 3M."""
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    cfg = dataclasses.replace(L.LearnerConfig.paper("paper-6x6"), method=method)
    phi = L.features(mdp, "tabular")
    st = L.init_state(mdp, cfg, phi)
    rng = np.random.default_rng(0)
    budget = 2_000_000
    while st.samples < budget:
        K.run_fast(mdp, cfg, phi, st, rng.random(1 << 20), 0, budget, 10**12)
    j_star, _ = exact.optimal_average_reward(mdp)
    j = exact.average_reward(mdp, exact.softmax(st.theta))
    assert st.status == 0
    assert j >= 0.9 * j_star, j / j_star
    assert 0.3 * j < st.mean_reward < j  # the all-time mean reward lags behind J(θ)
