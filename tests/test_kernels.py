"""The compiled kernel equals the reference on the same uniforms; it learns; it stops cleanly on divergence."""

import math
import sys

import numpy as np
import pytest
from numba import njit

from mac_core.learning import kernels as K
from mac_core.learning import learner_state as S
from mac_core.learning import learners as L
from mac_core.learning.config import LearnerConfig
from mac_core.model import features as F
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

# slip, walls, traps and sticky cells in one small map (stochastic outcome rows with several entries)
MIXED = GridSpec.from_text("S..#.\n.H.~.\n.#...\n...~G", slip=0.2, trap_reward=-0.5, stick=0.6)

CONFIGS = [
    LearnerConfig(),
    LearnerConfig(method="vanilla"),
    LearnerConfig(t_max=8, mlmc_variant="reference-code"),
    LearnerConfig(method="vanilla", lr_vanilla=0.3, optimizer="adagrad-mac"),
    LearnerConfig(optimizer="adagrad-mac", lr_vanilla=0.3),
    LearnerConfig(mlmc_variant="paper", schedule="theory"),
    LearnerConfig(optimizer="adagrad", features="coords", t_max=16),
    LearnerConfig(method="vanilla", vanilla_rollout=5, schedule="theory"),
    LearnerConfig(
        mlmc_variant="paper", features="coords", schedule="theory", lr_actor=0.5, lr_critic=0.5, lr_reward=0.5
    ),
    LearnerConfig(t_max=8, optimizer="adagrad", lr_actor=0.3, lr_critic=0.3, mlmc_variant="reference-code"),
    LearnerConfig(critic_radius=0.05, lr_critic=0.5),  # the projection binds
    LearnerConfig(critic_radius=0.05, lr_critic=0.5, features="coords", method="vanilla"),
    # the three formulations: every rollout from the start; episodes cut at the goal / a trap / a time-out
    LearnerConfig(rollout_start="restart", t_max=16),
    LearnerConfig(rollout_start="restart", method="vanilla", vanilla_rollout=6),
    LearnerConfig(episode_length=7, t_max=16, mlmc_variant="paper"),
    LearnerConfig(episode_length=5, method="vanilla", vanilla_rollout=4, optimizer="adagrad"),
    LearnerConfig(episode_length=3, rollout_start="restart", t_max=8, features="coords"),
]


def _label(cfg):
    return (
        f"{cfg.method}-{cfg.mlmc_variant}-{cfg.schedule}-{cfg.optimizer}-{cfg.features}-R{cfg.critic_radius}"
        f"-{cfg.rollout_start}-L{cfg.episode_length}"
    )


def _assert_same(a: S.LearnerState, b: S.LearnerState):
    """Bit for bit (stricter than agreement to 1e-12): the reference fixes the floating-point order."""
    for name in ("theta", "omega", "actor_accum", "critic_accum", "rng"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("eta", "h_sq_sum", "reward_sum"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("state", "t", "samples", "last_path_len", "status", "episode_samples"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("visits", "rollout_counts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.last_path[: a.last_path_len], b.last_path[: b.last_path_len])


def _both(mdp, cfg, iters, seed, chunks=None):
    """The readable learner and the kernel from the same state (and stream), the kernel in chunks."""
    phi = F.features(mdp, cfg.features)
    ref, fast = S.init_state(mdp, cfg, phi, seed=seed), S.init_state(mdp, cfg, phi, seed=seed)
    assert L.run(mdp, cfg, phi, ref, 10**12, iters) == ref.t
    work = K.workspace(mdp, cfg, phi)
    for n in chunks or [iters]:
        K.run_fast(mdp, cfg, phi, fast, 10**12, n, work)
    return ref, fast


@pytest.mark.parametrize("grid", ["paper-6x6", "mixed"])
@pytest.mark.parametrize("cfg", CONFIGS, ids=_label)
def test_fast_equals_reference(grid, cfg):
    mdp = TabularMDP.from_grid(MIXED if grid == "mixed" else PRESETS[grid])
    ref, fast = _both(mdp, cfg, 1500, seed=11)
    _assert_same(ref, fast)
    assert ref.status == 0 and ref.t == 1500


def test_fast_equals_reference_on_gymnasium_frozenlake():
    import gymnasium as gym

    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", is_slippery=True))
    cfg = LearnerConfig(lr_actor=0.2, lr_critic=0.2, lr_reward=0.2)
    ref, fast = _both(mdp, cfg, 1500, seed=12)
    _assert_same(ref, fast)


def test_fast_in_chunks_equals_reference_and_respects_the_budget():
    mdp = TabularMDP.from_grid(MIXED)
    cfg = LearnerConfig(t_max=16, optimizer="adagrad")
    ref, fast = _both(mdp, cfg, 1200, seed=13, chunks=[1, 2, 97, 600, 500])
    _assert_same(ref, fast)
    phi = F.features(mdp, cfg.features)
    st = S.init_state(mdp, cfg, phi)
    assert K.run_fast(mdp, cfg, phi, st, 500, 10**9) == st.t
    assert 500 <= st.samples < 516
    assert K.run_fast(mdp, cfg, phi, st, 10**9, 0) == 0 and K.run_fast(mdp, cfg, phi, st, 400, 10) == 0


@pytest.mark.parametrize("cfg", [CONFIGS[0], CONFIGS[1], CONFIGS[14]], ids=_label)
def test_snapshots_are_the_states_a_run_stopped_at_each_point_would_have(cfg):
    """One call with `stops` copies, at each stop, the state that a call ending at that stop leaves; stops
    passed at once with the one before (here 1005 and 1006 by a rollout of more than one sample) stay -1."""
    mdp = TabularMDP.from_grid(MIXED)
    phi = F.features(mdp, cfg.features)
    stops = np.array([1, 300, 1000, 1005, 1006, 2500, 2501, 4000], dtype=np.int64)
    one = S.init_state(mdp, cfg, phi, seed=21)
    snaps = K.snapshots(stops.size + 2, one)
    snaps.samples[:] = 99  # slots past the stops are left as they are
    K.run_fast(mdp, cfg, phi, one, 3000, 10**9, None, stops, snaps)
    by_stops = S.init_state(mdp, cfg, phi, seed=21)
    reached = 0
    for j, stop in enumerate(stops):
        if stop <= by_stops.samples:
            assert snaps.samples[j] == -1, j  # passed with an earlier stop
            continue
        if stop > one.samples:
            assert snaps.samples[j] == -1, j  # not reached in this call (it ended at the first iteration past 3000)
            continue
        K.run_fast(mdp, cfg, phi, by_stops, stop, 10**9)
        reached += 1
        assert (snaps.samples[j], snaps.t[j]) == (by_stops.samples, by_stops.t), j
        np.testing.assert_array_equal(snaps.theta[j], by_stops.theta)
        np.testing.assert_array_equal(snaps.omega[j], by_stops.omega)
        assert (snaps.eta[j], snaps.reward_sum[j]) == (by_stops.eta, by_stops.reward_sum)
    assert reached >= 4 and (snaps.samples[stops.size :] == 99).all() and snaps.samples[-3] == -1
    K.run_fast(mdp, cfg, phi, by_stops, 3000, 10**9)
    _assert_same(one, by_stops)  # the copies change nothing about the run


def test_the_compiled_stream_is_the_readable_one():
    """xoshiro256+ drawn inline by the kernel equals `xoshiro.py` (one uniform per draw: here a vanilla
    learner with N = 1 on a one-state, one-action MDP takes exactly 2 per iteration)."""
    from mac_core.learning import xoshiro

    mdp = TabularMDP(np.ones((1, 1, 1)), np.zeros((1, 1)), [1.0])
    cfg = LearnerConfig(method="vanilla", vanilla_rollout=1)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi, seed=5)
    words = st.rng.copy()
    K.run_fast(mdp, cfg, phi, st, 10**9, 1000)
    expected = words.copy()
    u = xoshiro.uniforms(expected, 2000)
    np.testing.assert_array_equal(st.rng, expected)
    assert 0.0 <= u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 4 * math.sqrt(1 / 12 / 2000)
    # xoshiro256+ from the state 1, 2, 3, 4
    g = xoshiro.Xoshiro256Plus(np.array([1, 2, 3, 4], dtype=np.uint64))
    first = [g.random() * 2**53 for _ in range(2)]  # worked by hand: s0 + s3 = 5, then 7 + 6·2^45
    assert first == [5 >> 11, 211106232532999 >> 11]


@pytest.mark.parametrize("features", ["tabular", "coords"])
def test_divergence_stops_both_paths_identically(features):
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    cfg = LearnerConfig(lr_actor=1e3, lr_critic=1e3, lr_reward=1e3, features=features)
    ref, fast = _both(mdp, cfg, 5000, seed=14)
    _assert_same(ref, fast)
    assert fast.status in (S.STATUS_NONFINITE, S.STATUS_EXPLODED) and fast.t < 5000
    for st in (ref, fast):
        assert np.isfinite(st.theta).all() and np.isfinite(st.omega).all() and np.isfinite(st.eta)


@pytest.mark.parametrize("method", ["mac", "vanilla"])
def test_learns_paper_6x6(method):
    """paper-6x6, lr 0.01, T_max 8, constant SGD, reference-code levels (vanilla rollout 3): >= 0.9 J*
    within 2M samples. Measured (5 seeds each): 0.9 J* first reached at 1.2-1.3M samples, 0.98 at 3M."""
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    cfg = LearnerConfig.paper("paper-6x6", method=method, mlmc_variant="reference-code")
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    budget = 2_000_000
    K.run_fast(mdp, cfg, phi, st, budget, 10**12)
    j_star, _ = exact.optimal_average_reward(mdp)
    j = exact.average_reward(mdp, exact.softmax(st.theta))
    assert st.status == 0
    assert j >= 0.9 * j_star, j / j_star
    assert 0.3 * j < st.mean_reward < j  # the all-time mean reward lags behind J(θ)


@njit(cache=True)
def _compiled_exp(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = math.exp(x[i])
    return out


def _py_exp(v):
    try:
        return math.exp(v)
    except OverflowError:  # (where C's exp returns inf)
        return math.inf


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="numba's own C math binding is kept off Linux")
def test_compiled_exp_is_glibc_core_with_python_bits():
    """The kernel's exp is bound by `libm.bind_c_math` (glibc's core, not numba's route through its helper
    library to the compatibility wrapper) and gives math.exp's bits."""
    import llvmlite.binding as ll
    from numba import _helperlib

    from mac_core.truth.libm import _exp_address

    ours = _exp_address()
    assert _helperlib.c_helpers["exp"] != ours
    assert ll.address_of_symbol("exp") == ours
    # the softmax's arguments (<= 0), and the whole range with its overflow and underflow ends
    x = np.concatenate([-np.random.default_rng(0).exponential(3.0, 200_000), np.linspace(-800, 800, 100_001)])
    expected = np.array([_py_exp(v) for v in x])
    assert _compiled_exp(x).tobytes() == expected.tobytes()
    theta = np.array([[0.3, -1.7, 2.25, 0.0, -0.01]])
    pi, cum = np.empty((1, 5)), np.empty((1, 5))
    K._refresh_row(theta, pi, cum, 0, 5)
    assert pi[0].tolist() == L.policy_row(theta[0])[0].tolist()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="numba's own C math binding is kept off Linux")
def test_the_exp_binding_is_checked_and_falls_back_to_numbas(monkeypatch):
    """`bind_c_math` binds only a function with math.exp's bits, and leaves numba's binding where numba's
    internals have moved."""
    import ctypes
    import ctypes.util

    import numba.core.externals

    from mac_core.truth import libm

    assert libm.same_bits_as_math_exp(libm._exp_address())
    other = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6").expm1  # a different function
    assert not libm.same_bits_as_math_exp(ctypes.cast(other, ctypes.c_void_p).value)
    try:
        libm.bind_c_math.cache_clear()
        monkeypatch.setattr(libm, "same_bits_as_math_exp", lambda addr: False)
        assert libm.bind_c_math() == ()
        libm.bind_c_math.cache_clear()
        monkeypatch.undo()
        monkeypatch.delattr(numba.core.externals, "c_math_functions")
        assert libm.bind_c_math() == ()
    finally:
        monkeypatch.undo()
        libm.bind_c_math.cache_clear()
        assert libm.bind_c_math() == ("exp",)  # bound again, as at import
