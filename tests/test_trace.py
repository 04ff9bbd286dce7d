"""The trace of one Step (`mac_core.learning.trace`): it ends where the Trainer's Step ended, its estimates
make its updates, and its level and probability are the level law's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mac_core.learning import learners
from mac_core.learning.config import TrainConfig
from mac_core.learning.estimators import (
    cut_mlmc_weights,
    fixed_weights,
    level_probabilities,
    mlmc_weights,
    rollout_length,
    sample_level,
)
from mac_core.learning.learner_state import draws_start, init_state
from mac_core.learning.trace import level_probability, trace_iteration, traced_step
from mac_core.learning.trainer import Trainer
from mac_core.learning.xoshiro import Xoshiro256Plus
from mac_core.model.features import features
from mac_core.model.grid import GridSpec
from mac_core.model.mdp import TabularMDP

MIXED = GridSpec.from_text("S.~.\n.#H.\n..~G", slip=0.1)
"""Walls, a trap, sticky cells and slip: every outcome kind."""

FORMULATIONS = {
    "paper": dict(),
    "restart": dict(rollout_start="restart", t_max=32),
    "episodes": dict(episode_length=200, mlmc_variant="reference-code", optimizer="adagrad-mac"),
    "theory": dict(schedule="theory", features="coords"),
    "adagrad": dict(optimizer="adagrad", mlmc_variant="reference-code"),
    "projection": dict(critic_radius=0.05, lr_critic=0.5),
}


def _trainer(grid="paper-6x6", **kw) -> Trainer:
    base = dict(map=grid, t_max=8, seeds=(0, 1), budget=1_000_000, record_points=20, tau_points=1, lr_actor=0.05)
    base.update(lr_critic=0.05, lr_reward=0.05)
    base.update(kw)
    return Trainer(TrainConfig(**base))


@pytest.mark.parametrize("grid", ["paper-6x6", MIXED], ids=["paper-6x6", "mixed"])
@pytest.mark.parametrize("name", list(FORMULATIONS))
def test_the_trace_ends_where_the_trainers_step_ended(name, grid):
    tr = _trainer(grid, **FORMULATIONS[name])
    tr.advance(3_000)  # θ, ω, η away from 0, so every update moves something
    moved = 0
    for _ in range(15):
        before = {(r.method, r.seed): r.state.copy() for r in tr.runs}
        traces = traced_step(tr)
        assert {(x.method, x.seed) for x in traces} == set(before)
        for x in traces:
            run = next(r for r in tr.runs if (r.method, r.seed) == (x.method, x.seed))
            assert x.matches, (name, x.method, x.seed, x.t)
            assert x.eta_next == run.state.eta
            np.testing.assert_array_equal(x.omega_next, run.state.omega)
            np.testing.assert_array_equal(x.theta_next, run.state.theta)
            # what it started from is the state before the Step, and the rollout is the one the kernel kept
            b = before[(x.method, x.seed)]
            assert (x.t, x.samples, x.eta) == (b.t, b.samples, b.eta)
            np.testing.assert_array_equal(x.theta, b.theta)
            np.testing.assert_array_equal(x.states, run.state.last_path[: run.state.last_path_len])
            assert run.state.samples == b.samples + x.n
            moved += bool(np.any(x.theta_next != x.theta))
    assert moved > 0
    assert {x.method for x in traces} == {"mac", "vanilla"}
    if name == "projection":
        assert any(x.projected for x in traces)


def test_a_mistaken_trace_is_caught():
    """`matches` compares for real: the same trace against a state one iteration further is False."""
    tr = _trainer()
    tr.advance(2_000)
    run = tr.runs[0]
    start = run.state.copy()
    traced_step(tr)
    later = run.state.copy()
    assert trace_iteration(tr.mdp, run.cfg, tr.phi, start, after=later).matches
    tr.step()
    assert not trace_iteration(tr.mdp, run.cfg, tr.phi, start, after=run.state).matches


def test_the_estimates_make_the_updates():
    """Under constant-step SGD without projection: η' = η + γf, ω' = ω + βg, θ' = θ + αh exactly, and f, g, h
    are Σ w_i f_i, Σ w_i δ_i φ(s_i), Σ w_i δ_i ∇log π with the MLMC weights of the level (1/N for vanilla)."""
    tr = _trainer(seeds=(0, 1, 2))
    tr.advance(5_000)
    seen_levels = set()
    for _ in range(20):
        for x in traced_step(tr):
            assert x.eta_next == x.eta + x.gamma * x.f
            np.testing.assert_array_equal(x.omega_next, x.omega + x.beta * x.g)
            np.testing.assert_array_equal(x.theta_next, x.theta + x.alpha * x.h)
            if x.level is None:
                np.testing.assert_array_equal(x.weights, fixed_weights(x.n))
            else:
                seen_levels.add(x.level)
                np.testing.assert_array_equal(x.weights, mlmc_weights(x.level, x.cfg.t_max))
                if x.correction_dropped:  # 2^j > T_max (the paper's law): one sample, l = l^0
                    assert 2**x.level > x.cfg.t_max and x.n == 1 and x.f == x.f_terms[0]
                else:
                    f0, f1, fj = x.level_means(x.f_terms)
                    assert x.f == pytest.approx(f0 + 2**x.level * (fj - f1), abs=1e-12)
            assert x.f == pytest.approx(float(x.weights @ x.f_terms), abs=1e-12)
            g = sum(w * d * tr.phi[s] for w, d, s in zip(x.weights, x.delta, x.states, strict=False))
            np.testing.assert_allclose(x.g, g, atol=1e-12)
            h = np.zeros_like(x.theta)
            for w, d, s, a in zip(x.weights, x.delta, x.states, x.actions, strict=False):
                pi, _ = learners.policy_row(x.theta[s])
                h[s] -= w * d * pi
                h[s, a] += w * d
            np.testing.assert_allclose(x.h, h, atol=1e-12)
            # the visited states are where h can be nonzero
            assert set(np.flatnonzero(np.abs(x.h).sum(axis=1))) <= set(x.visited.tolist())
    assert len(seen_levels) >= 2


def test_an_episode_cut_rollout_is_traced_with_its_cut_weights():
    tr = _trainer(episode_length=5, t_max=16, seeds=(0, 1, 2, 3))
    cut = 0
    for _ in range(30):
        for x in traced_step(tr):
            assert x.matches
            if x.method == "mac" and x.cut:
                cut += 1
                np.testing.assert_array_equal(x.weights, cut_mlmc_weights(x.n))
                assert x.level_means(x.f_terms) is None
    assert cut > 0


@pytest.mark.parametrize("variant", ["paper", "reference-code"])
@pytest.mark.parametrize("start", ["continue", "restart"])
def test_the_level_and_its_probability_are_the_level_law(variant, start):
    """j is the inversion of the stream's level uniform (after the start's uniform where one is drawn), the
    rollout asked for is 2^j (or 1), P(j) is the law's, and the levels' frequencies over many iterations fit
    the law within 4 standard errors."""
    grid = GridSpec.from_text("S..\n...\n..G")
    mdp = TabularMDP.from_grid(grid)
    cfg = TrainConfig(map=grid, t_max=8, mlmc_variant=variant, rollout_start=start).learner("mac")
    phi = features(mdp, "tabular")
    state = init_state(mdp, cfg, phi, seed=7)
    n_iter = 1_500
    counts = np.zeros(64, dtype=np.int64)
    for _ in range(n_iter):
        stream = Xoshiro256Plus(state.rng.copy())
        if draws_start(cfg):
            stream.random()
        u = stream.random()
        x = trace_iteration(mdp, cfg, phi, state)
        assert x.level == sample_level(u, variant, cfg.t_max)
        assert x.n_drawn == rollout_length(x.level, cfg.t_max) == x.n
        law = level_probabilities(variant, cfg.t_max)  # P(j) for j <= j_max; the paper's law goes on as 2^-j
        assert x.level_probability == (law[x.level - 1] if x.level <= len(law) else 2.0**-x.level)
        counts[x.level] += 1
        learners.run(mdp, cfg, phi, state, 10**12, 1)
    p = level_probabilities(variant, cfg.t_max)
    for j, pj in enumerate(p, start=1):
        se = math.sqrt(pj * (1 - pj) / n_iter)
        assert abs(counts[j] / n_iter - pj) < 4 * se, (j, counts[j], pj)
    if variant == "paper":  # the rest, 2^-j_max: the dropped corrections (N = 1)
        dropped = counts[4:].sum() / n_iter
        assert abs(dropped - 0.125) < 4 * math.sqrt(0.125 * 0.875 / n_iter)
    else:
        assert counts[4:].sum() == 0


def test_level_probability_by_hand():
    assert level_probability(1, "paper", 16) == 0.5
    assert level_probability(5, "paper", 16) == 2**-5  # beyond j_max: drawn, then the correction is dropped
    assert level_probability(3, "reference-code", 8) == pytest.approx(0.125 / (1 - 0.125))
    assert level_probability(4, "reference-code", 8) == 0.0


def test_a_rejected_step_is_traced_as_rejected():
    tr = _trainer(lr_reward=1000.0, lr_actor=0.01, lr_critic=0.01, seeds=(0,), method="mac")
    for _ in range(2_000):
        traces = traced_step(tr)
        if not traces:
            break
        (x,) = traces
        assert x.matches
        if x.rejected:
            assert x.rejected == ("eta",)
            assert x.eta_next == x.eta and abs(x.eta + x.gamma * x.f) > 1e6
            return
    pytest.fail("the run never diverged")
