"""What one iteration of Algorithm 1 did, line by line: the explanation behind the Train page's Step (docs/design.md §4).

The Trainer steps with the compiled kernel, and the kernel makes the same iteration as the readable learner
from the same state and stream, bit for bit (§8). So `record_step` copies each run's state, lets the Trainer
step, and `StepRecord.trace` replays the copy through `learners.iteration`, which hands over what it
computed on the way:

    line 3      the level j_t ~ Geom(1/2) and its probability P(j = j_t) under the run's level law
    lines 4-8   the rollout s^1 .. s^{n+1}, its actions and rewards (cut where an episode ended)
    line 9      the per-sample terms δ_i, f_i, g_i, h_i, their weights w_i and the estimates f, g, h
    line 10     the step sizes γ_t, β_t, α_t and the updates of η, ω and θ

`IterationTrace.matches` says whether the replay ended where the Trainer's Step did (the same θ, ω, η,
state, counters and stream); tests hold it on every formulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mac_core.model.features import is_one_hot
from mac_core.model.mdp import TabularMDP, initial_tables, outcome_tables

from . import learners
from .config import LearnerConfig
from .estimators import j_max, level_probabilities, rollout_length
from .learner_state import STATUS_OK, LearnerState
from .xoshiro import Xoshiro256Plus

if TYPE_CHECKING:
    from .trainer import Trainer


def level_probability(j: int, variant: str, t_max: int) -> float:
    """P(j_t = j) under the level law: 2^-j (``paper``, where a j with 2^j > T_max drops the correction), or
    2^-j / (1 - 2^-j_max) for j <= j_max (``reference-code``, which redraws deeper levels; 0 beyond)."""
    if j < 1:
        return 0.0
    if j <= j_max(t_max):
        return float(level_probabilities(variant, t_max)[j - 1])
    return 0.5**j if variant == "paper" else 0.0


@dataclass(frozen=True, eq=False)
class IterationTrace:
    """One iteration t of one run: θ_t, ω_t, η_t in, what each line of Algorithm 1 computed, θ_{t+1}, ω_{t+1},
    η_{t+1} out. Arrays are copies (the run goes on without changing them)."""

    method: str
    """'mac' or 'vanilla'."""
    seed: int
    cfg: LearnerConfig
    t: int
    """The iteration's index t (its parameters go from θ_t to θ_{t+1})."""
    samples: int
    """Samples the run had processed before this iteration."""
    fresh_start: bool
    """Was s^1_t drawn from the initial distribution (restart, or a new episode), not where the last rollout ended?"""
    level: int | None
    """MAC's level j_t (None for vanilla AC)."""
    level_probability: float | None
    """P(j = j_t) under the run's level law (None for vanilla AC)."""
    n_drawn: int
    """The rollout length the iteration asked for: 2^j_t (1 when the correction is dropped), or vanilla's N."""
    states: np.ndarray
    """s^1 .. s^{n+1} (state indices)."""
    actions: np.ndarray
    """a^1 .. a^n."""
    rewards: np.ndarray
    """r^1 .. r^n."""
    weights: np.ndarray
    """w_1 .. w_n: l = Σ_i w_i l_i (MLMC: 0, -1 over the rest of the first half, +1 over the second; vanilla: 1/n)."""
    delta: np.ndarray
    """δ_i = r_i - η_t + φ(s_{i+1})ᵀω_t - φ(s_i)ᵀω_t."""
    f: float
    """The estimate f (MLMC or the mean) of f_i = r_i - η_t."""
    g: np.ndarray
    """The estimate g of g_i = δ_i φ(s_i) (the critic's direction, shape of ω)."""
    h: np.ndarray
    """The estimate h of h_i = δ_i ∇_θ log π_θt(a_i|s_i) (the actor's direction, shape of θ)."""
    gamma: float
    beta: float
    alpha: float
    """The step sizes γ_t, β_t, α_t of this iteration."""
    projected: bool
    """Did Π onto ‖ω‖ <= R_ω change ω?"""
    eta: float
    omega: np.ndarray
    theta: np.ndarray
    """θ_t, ω_t, η_t."""
    eta_next: float
    omega_next: np.ndarray
    theta_next: np.ndarray
    """θ_{t+1}, ω_{t+1}, η_{t+1} (as before when the step was rejected)."""
    rejected: tuple[str, ...] = ()
    """The parts ("eta", "omega", "theta") whose update diverged, so the step was not taken; () when it was."""
    matches: bool | None = None
    """Did the Trainer's Step end in the same state (θ, ω, η, current state, counters, stream)? None: not compared."""
    one_hot: bool = True
    """Tabular features (φ(s) = e_s, so ω holds one value per state)?"""

    @property
    def n(self) -> int:
        """Samples the rollout took (fewer than `n_drawn` when an episode ended inside it)."""
        return len(self.actions)

    @property
    def cut(self) -> bool:
        return self.n < self.n_drawn

    @property
    def correction_dropped(self) -> bool:
        """``paper`` level law with 2^j_t > T_max: N = 1 and the estimate is l^0."""
        return self.level is not None and rollout_length(self.level, self.cfg.t_max) == 1

    @property
    def f_terms(self) -> np.ndarray:
        """f_i = r_i - η_t."""
        return self.rewards - self.eta

    def level_means(self, x: np.ndarray) -> tuple[float, float, float] | None:
        """(l^0, l^{j-1}, l^j) of per-sample terms x (l^k = mean of the first 2^k), for an uncut MLMC rollout of
        2^j samples; None otherwise. l = l^0 + 2^j (l^j - l^{j-1})."""
        if self.level is None or self.cut or self.correction_dropped:
            return None
        j = self.level
        x = np.asarray(x, dtype=np.float64)
        return float(x[0]), float(x[: 1 << (j - 1)].mean()), float(x[: 1 << j].mean())

    @property
    def visited(self) -> np.ndarray:
        """The states s^1 .. s^n where actions were taken, each once, in the order of their first visit."""
        _, first = np.unique(self.states[: self.n], return_index=True)
        return self.states[np.sort(first)]


def trace_iteration(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    seed: int = 0,
    after: LearnerState | None = None,
) -> IterationTrace:
    """The next iteration of a run at `state` (left unchanged), replayed by the readable learner from its
    stream. With `after` (the state a Step left), `matches` says whether both ended in the same state."""
    probe = state.copy()
    probe.extra.pop("diverged", None)
    seen: dict = {}
    tables = (outcome_tables(mdp), initial_tables(mdp))
    learners.iteration(mdp, cfg, phi, probe, Xoshiro256Plus(probe.rng).random, tables, trace=seen)
    N = int(seen["N"])
    s = np.array(seen["s"][: N + 1])
    a = np.array(seen["a"][:N])
    r = np.array(seen["r"][:N])
    eta, omega = state.eta, state.omega
    delta = np.array(
        [r[i] - eta + learners.dot(phi[s[i + 1]], omega) - learners.dot(phi[s[i]], omega) for i in range(N)]
    )
    J = seen.get("J") if cfg.method == "mac" else None
    ok = probe.status == STATUS_OK
    if not ok:  # the kernel leaves a rejected iteration's stream where it began, to replay it
        probe.rng[:] = state.rng
    matches = None if after is None else _same(probe, after)
    return IterationTrace(
        method=cfg.method,
        seed=seed,
        cfg=cfg,
        t=state.t,
        samples=state.samples,
        fresh_start=cfg.rollout_start == "restart" or 0 < cfg.episode_length <= state.episode_samples,
        level=None if J is None else int(J),
        level_probability=None if J is None else level_probability(int(J), cfg.mlmc_variant, cfg.t_max),
        n_drawn=rollout_length(int(J), cfg.t_max) if J is not None else cfg.rollout,
        states=s,
        actions=a,
        rewards=r,
        weights=np.array(seen["w"][:N], dtype=np.float64),
        delta=delta,
        f=float(seen["f"]),
        g=np.array(seen["g"]),
        h=np.array(seen["h"]),
        gamma=float(seen["gamma"]),
        beta=float(seen["beta"]),
        alpha=float(seen["alpha"]),
        projected=bool(seen["norm"] > cfg.critic_radius),
        eta=float(eta),
        omega=omega.copy(),
        theta=state.theta.copy(),
        eta_next=float(probe.eta),
        omega_next=probe.omega.copy(),
        theta_next=probe.theta.copy(),
        rejected=() if ok else tuple(probe.extra.get("diverged", ())),
        matches=matches,
        one_hot=is_one_hot(phi),
    )


def _same(a: LearnerState, b: LearnerState) -> bool:
    return bool(
        a.eta == b.eta
        and np.array_equal(a.omega, b.omega)
        and np.array_equal(a.theta, b.theta)
        and (a.state, a.t, a.samples, a.status) == (b.state, b.t, b.samples, b.status)
        and np.array_equal(a.rng, b.rng)
    )


@dataclass(eq=False)
class StepRecord:
    """One Step of a Trainer: each stepped run's config and its state before and after, replayed on demand
    (`trace`, kept once made): a long rollout takes the readable learner a while, so a page replays only
    the runs it shows."""

    mdp: TabularMDP
    phi: np.ndarray
    runs: dict
    """{(method, seed): (its LearnerConfig, its state before the Step, its state after)} (copies)."""
    _traces: dict = field(default_factory=dict)

    @property
    def keys(self) -> list[tuple[str, int]]:
        return list(self.runs)

    @property
    def samples(self) -> int:
        """Samples the Step took over all its runs (what replaying all of them costs)."""
        return sum(after.samples - before.samples for _, before, after in self.runs.values())

    @property
    def replayed(self) -> list[tuple[str, int]]:
        """The runs `trace` has replayed so far."""
        return [key for key in self.runs if key in self._traces]

    def trace(self, method: str, seed: int) -> IterationTrace:
        key = (method, seed)
        if key not in self._traces:
            cfg, before, after = self.runs[key]
            self._traces[key] = trace_iteration(self.mdp, cfg, self.phi, before, seed=seed, after=after)
        return self._traces[key]


def record_step(trainer: Trainer) -> StepRecord:
    """`trainer.step()` (one iteration of every unfinished run, by the kernel), remembering where each run
    started and ended so that `StepRecord.trace` can replay it."""
    before = [(run, run.state.copy()) for run in trainer.runs if not trainer.run_done(run)]
    trainer.step()
    runs = {(run.method, run.seed): (run.cfg, state, run.state.copy()) for run, state in before}
    return StepRecord(trainer.mdp, trainer.phi, runs)


def traced_step(trainer: Trainer) -> tuple[IterationTrace, ...]:
    """`trainer.step()`, and what each of its iterations did, replayed by the readable learner from the state
    and stream it started from."""
    record = record_step(trainer)
    return tuple(record.trace(*key) for key in record.keys)


__all__ = ["IterationTrace", "StepRecord", "level_probability", "record_step", "trace_iteration", "traced_step"]
