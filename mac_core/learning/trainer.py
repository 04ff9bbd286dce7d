"""Multi-seed training in chunks (docs/design.md §5): start / pause / resume / step, exact metrics, save / load.

A `Trainer` holds one `Run` per (method, seed). `advance(n)` moves every run n samples further with the
fast kernel, spreading runs over the cores (the kernel releases the GIL), and records the exact metrics
at fixed sample thresholds. Each run draws its uniforms from its own stream (xoshiro256+, kept in the
learner state), so how a run is chunked never changes what it does and a saved run resumes bit for bit.
`Worker` advances a trainer in a background thread.
"""

from __future__ import annotations

import functools
import json
import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import ThreadpoolController

from mac_core.model import network
from mac_core.model.features import features, one_hot
from mac_core.model.mdp import TabularMDP, initial_tables
from mac_core.truth import exact
from mac_core.truth.recorder import TAU_MAX_STATES, Recorder

from . import network_kernel
from .config import ConfigError, LearnerConfig, TrainConfig
from .kernels import Snapshots, Work, run_fast, snapshots, workspace
from .learner_state import LearnerState, check_shapes, init_state
from .learners import draw_initial, explain_divergence
from .records import COLUMNS, Point, Records
from .xoshiro import Xoshiro256Plus

FORMAT = "mac-lab-trainer/2"
"""Save-file format (2: the random stream is xoshiro256+ inside the learner state, keyed by the method's
name; the MDP is saved when the trainer was given one)."""
SNAPSHOT_BYTES = 1 << 20
"""Room per run for copies of its state at record points (`kernels.snapshots`): 218 points of a 10×10 run
per kernel call, 6 of a 60×60 one (whose records are fewer anyway, `record_schedule`)."""


@dataclass
class Run:
    """One learner with its randomness and its recorded metrics."""

    method: str
    seed: int
    cfg: LearnerConfig
    state: LearnerState
    work: Work
    snaps: Snapshots
    """Room for copies of the state at record points (`kernels.snapshots`)."""
    next_record: int = 0
    stop_reason: str = ""
    wall: float = 0.0
    records: Records = field(default_factory=Records)


def record_schedule(record_points: int, tau_points: int, n_states: int) -> tuple[int, int]:
    """(record points, τ_mix points) per run: as configured up to `FULL_RECORDS_UP_TO` states; beyond,
    records scale down by (900/S)^1.5 (to at least 40) and τ_mix points by (200/S)² (to at least 5).

    A sparse record costs about S^1.3 (`python -m mac_core bench`: ~0.4 ms at 900 states, 3-5 ms at 3,600) and
    would otherwise outlast the training itself on big grids; τ_mix still takes dense matrix powers (S³),
    so it keeps the old, steeper scaling, and above `metrics.TAU_MAX_STATES` it is not computed."""
    if n_states > TAU_MAX_STATES:
        tau_points = 0  # not computed at all (metrics.TAU_MAX_STATES)
    points = record_points
    if n_states > FULL_RECORDS_UP_TO:
        points = min(record_points, max(40, round(record_points * (FULL_RECORDS_UP_TO / n_states) ** 1.5)))
    taus = min(tau_points, points)
    if n_states > 200:
        taus = min(taus, max(5, round(tau_points * (200 / n_states) ** 2)))
    return points, taus


FULL_RECORDS_UP_TO = 900
"""Grids up to this many reachable states (30×30) record as many points as configured."""


def method_key(method: str) -> int:
    """The method's name as an integer, the second word of its runs' seed: streams are keyed by the name,
    not by the method's place in `config.methods`, so a (seed, method) pair draws the same stream whichever
    other methods run beside it (docs/design.md §5)."""
    return int.from_bytes(method.encode(), "little")


@functools.cache
def _blas() -> ThreadpoolController:
    """The BLAS libraries of this process, found once (finding them scans the loaded libraries, ~1 ms)."""
    return ThreadpoolController()


class Trainer:
    """K seeds of one or both methods on one MDP, advanced in chunks; thread-safe to read while advancing."""

    def __init__(self, config: TrainConfig, mdp: TabularMDP | None = None):
        self.config = config
        self.spec = config.grid_spec()
        self.custom_mdp = mdp is not None
        """Was the MDP given (then it is saved with the runs) rather than built from the config's grid?"""
        self.mdp = mdp if mdp is not None else TabularMDP.from_grid(self.spec)
        self.phi = features(self.mdp, config.features)
        self.mlp = config.features == "mlp"
        """Actor and critic are the authors' networks (`phi` is their inputs; records read the policy table
        and the values the networks give every state, so the recorder sees one-hot features)."""
        self.recorder = Recorder(self.mdp, one_hot(self.mdp.n_states) if self.mlp else self.phi)
        self.notes: list[str] = []
        """Things a user should know about this experiment (J* not certified)."""
        try:
            self.j_star, _ = exact.optimal_average_reward(self.mdp)
        except exact.NotConverged as e:
            self.j_star = e.J
            self.notes.append(str(e))
        self.record_points, self.tau_points = record_schedule(
            config.record_points, config.tau_points, int(self.mdp.reachable.sum())
        )
        self.lock = threading.Lock()
        self.runs = [self._new_run(m, s) for m in config.methods for s in config.seeds]
        # every run starts from θ = 0, ω = 0, η = 0: the first record is the same for all, computed once
        # (the networks start from each seed's own draw: each run is recorded)
        first = self.runs[0]
        for run in self.runs if self.mlp else [first]:
            self._record(run, Point.of(run.state, run.wall), 0, force_tau=True)
        for run in self.runs:
            if not self.mlp:
                run.records = Records.from_dict(first.records.to_dict())
            run.next_record = 1

    def _new_run(self, method: str, seed: int) -> Run:
        cfg = self.config.learner(method)
        # one independent stream per (seed, method name): the same seed gives the same run on any page or CLI
        state = init_state(
            self.mdp, cfg, self.phi, seed=np.random.SeedSequence([seed, method_key(method)]), net_seed=seed
        )
        # the first uniform of the stream draws the start state
        state.state = draw_initial(initial_tables(self.mdp), Xoshiro256Plus(state.rng).random())
        check_shapes(self.mdp, cfg, self.phi, state)  # once: the kernel calls skip it
        room = max(1, min(self.record_points + 1, SNAPSHOT_BYTES // (8 * (state.theta.size + state.omega.size))))
        work = (network_kernel.workspace if self.mlp else workspace)(self.mdp, cfg, self.phi)
        return Run(method, seed, cfg, state, work, snapshots(room, state))

    # -- progress ------------------------------------------------------------------------------
    @property
    def budget(self) -> int:
        return self.config.budget

    def run_done(self, run: Run) -> bool:
        return bool(run.stop_reason) or run.state.samples >= self.budget

    @property
    def done(self) -> bool:
        return all(self.run_done(r) for r in self.runs)

    def samples(self, method: str | None = None) -> int:
        """Samples processed so far (summed over seeds, for one method or all)."""
        return sum(r.state.samples for r in self.runs if method in (None, r.method))

    def samples_per_second(self, method: str | None = None) -> float:
        """Throughput of one core for this method (samples over the time its runs spent advancing)."""
        runs = [r for r in self.runs if method in (None, r.method)]
        wall = sum(r.wall for r in runs)
        return sum(r.state.samples for r in runs) / wall if wall > 0 else 0.0

    # -- advancing -----------------------------------------------------------------------------
    def advance(self, n_samples: int, should_stop=None, workers: int | None = None) -> None:
        """Move every unfinished run `n_samples` further (not past the budget), recording on the way."""
        # the runs furthest behind first: a caller that stops early (`should_stop`) keeps them level
        todo = sorted((r for r in self.runs if not self.run_done(r)), key=lambda r: r.state.samples)
        workers = workers or min(len(todo), os.cpu_count() or 1)
        # runs are spread over the cores; multi-threaded BLAS inside the exact metrics would fight them
        with _blas().limit(limits=1, user_api="blas"):
            if workers <= 1 or len(todo) <= 1:
                for r in todo:
                    self._advance_run(r, r.state.samples + n_samples, should_stop)
            else:
                with ThreadPoolExecutor(max_workers=workers) as pool:
                    list(pool.map(lambda r: self._advance_run(r, r.state.samples + n_samples, should_stop), todo))

    def step(self) -> None:
        """One iteration of every unfinished run, recorded (for stepping through by hand)."""
        for run in self.runs:
            if self.run_done(run):
                continue
            self._kernel(run, self.budget, 1)
            if self._check(run):
                self._record(run, Point.of(run.state, run.wall), run.next_record, force_tau=False)
                while self._threshold(run.next_record) <= run.state.samples:
                    run.next_record += 1

    def _threshold(self, i: int) -> int:
        return round(i * self.budget / self.record_points)

    def _advance_run(self, run: Run, target: int, should_stop) -> None:
        """Advance `run` to `target` samples in as few kernel calls as its snapshot room allows (one, on small
        grids): the kernel copies the state at each record point it passes, and the records are made from
        the copies after the call. One call per chunk keeps the GIL, which a record needs, out of the loop."""
        target = min(target, self.budget)
        room = run.snaps.theta.shape[0]
        while run.state.samples < target and not run.stop_reason:
            if should_stop is not None and should_stop():
                return
            first = run.next_record
            points = (self._threshold(i) for i in range(first, min(first + room, self.record_points + 1)))
            stops = [x for x in points if x <= target]
            stop_at = stops[-1] if stops else target
            s0, w0 = run.state.samples, run.wall
            self._kernel(run, stop_at, 1 << 62, np.asarray(stops, dtype=np.int64))
            reached = run.snaps.samples
            for j in range(len(stops)):
                if reached[j] >= 0:  # a record point reached (-1: passed at once with the one before, or not reached)
                    # the wall time at the copy, in proportion to the samples of this call
                    wall = w0 + (run.wall - w0) * (reached[j] - s0) / max(run.state.samples - s0, 1)
                    self._record(run, Point.copy(run.snaps, j, wall), first + j, force_tau=False)
                    if run.stop_reason:  # the metrics there were not finite: no records after it
                        break
            while self._threshold(run.next_record) <= run.state.samples:
                run.next_record += 1
            if not self._check(run):
                return

    def _kernel(self, run: Run, max_samples: int, max_iters: int, stops: np.ndarray | None = None) -> None:
        t0 = time.perf_counter()
        snaps = run.snaps if stops is not None else None
        fast = network_kernel.run_fast if self.mlp else run_fast
        fast(self.mdp, run.cfg, self.phi, run.state, max_samples, max_iters, run.work, stops, snaps, checked=True)
        run.wall += time.perf_counter() - t0

    def _check(self, run: Run) -> bool:
        """Stop a diverged run with a reason naming what diverged and when (never raise, never record NaN)."""
        if run.state.status == 0:
            return True
        reason = explain_divergence(self.mdp, run.cfg, self.phi, run.state)  # either learner's, by features
        with self.lock:
            run.stop_reason = reason
        return False

    def _record(self, run: Run, at: Point, index: int, force_tau: bool) -> None:
        """Record the exact metrics of the run's state `at` record point `index` (τ_mix on its own schedule)."""
        every = max(1, self.record_points // self.tau_points) if self.tau_points else 0
        with_tau = force_tau or bool(every and index % every == 0)
        if self.mlp:  # the policy table and the values the networks give every state; ∇J by backprop
            logits, cache = network.forward(at.theta, self.phi, self.mdp.n_actions)
            grad = np.zeros_like(logits)
            J, _, crit, tau = self.recorder(logits, self.critic_values(at.omega), with_tau, exact.TAU_CAP, grad)
            grad_norm = float(np.linalg.norm(network.backward(at.theta, self.phi, cache, grad)))
        else:
            J, grad_norm, crit, tau = self.recorder(at.theta, at.omega, with_tau, exact.TAU_CAP)
        if tau is None:
            tau = run.records.columns["tau_mix"][-1]
        row = {
            "samples": at.samples,
            "iterations": at.t,
            "J": J,
            "grad_norm": grad_norm,
            "eta": at.eta,
            "mean_reward": at.reward_sum / at.samples if at.samples else 0.0,
            "critic_error": crit,
            "tau_mix": tau,
            "wall_time": at.wall,
        }
        with self.lock:
            reason = run.records.add(row, self.j_star)
            if reason:
                run.stop_reason = reason

    # -- reading -------------------------------------------------------------------------------
    def policy_logits(self, theta: np.ndarray) -> np.ndarray:
        """The softmax logits (S, A) of a run's actor θ: θ itself, or the actor network's outputs."""
        return network.policy_logits(theta, self.phi, self.mdp.n_actions) if self.mlp else theta

    def critic_values(self, omega: np.ndarray) -> np.ndarray:
        """V_ω(s) of every state (S,): Φω, or the critic network's outputs."""
        return network.values(omega, self.phi) if self.mlp else self.phi @ omega

    def rollout_counts(self, method: str) -> np.ndarray:
        """How many updates used each rollout length N (index N), over the seeds of `method`."""
        return np.sum([r.state.rollout_counts for r in self.runs if r.method == method], axis=0)

    def table(self) -> dict[str, np.ndarray]:
        """All records as equal-length arrays: method, seed and the COLUMNS."""
        with self.lock:
            parts = [(r.method, r.seed, {k: list(v) for k, v in r.records.columns.items()}) for r in self.runs]
        out = {"method": [], "seed": []}
        out.update({c: [] for c in COLUMNS})
        for method, seed, rec in parts:
            n = len(rec["samples"])
            out["method"] += [method] * n
            out["seed"] += [seed] * n
            for c in COLUMNS:
                out[c] += rec[c]
        arrays = {c: np.asarray(v, dtype=np.float64) for c, v in out.items() if c not in ("method",)}
        arrays["method"] = np.asarray(out["method"], dtype=object)
        for c in ("seed", "samples", "iterations"):
            arrays[c] = arrays[c].astype(np.int64)
        return {c: arrays[c] for c in ("method", "seed", *COLUMNS)}

    @functools.cached_property
    def j_min(self) -> float:
        """The least average reward any policy earns (`exact.gain_range`): the floor of J, below which no
        interval or band is drawn (the least reward of a reachable state, if the solve does not converge)."""
        try:
            return float(exact.gain_range(self.mdp)[0]) + 0.0  # + 0.0: -0.0 reads 0
        except exact.NotConverged:
            return float(self.mdp.R[self.mdp.reachable].min())

    def results(self) -> Results:
        return Results(
            self.config,
            self.table(),
            self.j_star,
            {f"{r.method}/{r.seed}": r.stop_reason for r in self.runs},
            {f"{r.method}/{r.seed}": r.records.collapsed_at for r in self.runs if r.records.collapsed_at},
            self.j_min,
        )

    # -- save / load ---------------------------------------------------------------------------
    def to_json(self) -> str:
        with self.lock:
            runs = [
                {
                    "method": r.method,
                    "seed": r.seed,
                    "state": r.state.to_dict(),
                    "next_record": r.next_record,
                    "stop_reason": r.stop_reason,
                    "wall": r.wall,
                    **r.records.to_dict(),
                }
                for r in self.runs
            ]
        data = {"format": FORMAT, "config": self.config.to_dict(), "runs": runs}
        if self.custom_mdp:
            data["mdp"] = self.mdp.to_dict()
        return json.dumps(data)

    @staticmethod
    def saved_config(text: str, notes: list[str] | None = None) -> TrainConfig:
        """The config of a saved training of any format (older ones too; see `TrainConfig.from_dict` for
        `notes`), to start it again when its runs cannot be resumed."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"config: not valid JSON ({e})") from None
        if not isinstance(data, dict) or not isinstance(data.get("config"), dict):
            raise ConfigError("config: not a saved MAC Lab training (no config in it)")
        return TrainConfig.from_dict(data["config"], notes)

    @classmethod
    def from_json(cls, text: str) -> Trainer:
        data = json.loads(text)
        fmt = data.get("format") if isinstance(data, dict) else None
        if fmt != FORMAT:
            if isinstance(fmt, str) and fmt.startswith("mac-lab-trainer/"):
                raise ValueError(
                    f"this training was saved by an older MAC Lab ({fmt}; this one reads {FORMAT}): "
                    "its random streams cannot be resumed; start it again from its config "
                    "(`saved_config`, or `python -m mac_core train --config FILE`)"
                )
            raise ValueError(f"not a saved MAC Lab training (missing format {FORMAT!r})")
        mdp = TabularMDP.from_dict(data["mdp"]) if "mdp" in data else None
        self = cls(TrainConfig.from_dict(data["config"]), mdp=mdp)
        for run, saved in zip(self.runs, data["runs"], strict=True):
            if (run.method, run.seed) != (saved["method"], saved["seed"]):
                raise ValueError("saved runs do not match the saved config")
            run.state = LearnerState.from_dict(saved["state"])
            check_shapes(self.mdp, run.cfg, self.phi, run.state)  # the kernel calls trust the shapes
            run.next_record = saved["next_record"]
            run.stop_reason = saved["stop_reason"]
            run.wall = saved["wall"]
            run.records = Records.from_dict(saved)
        return self


class Results:
    """Recorded metrics of a finished (or partial) experiment."""

    def __init__(
        self,
        config: TrainConfig,
        table: dict,
        j_star: float,
        stops: dict,
        collapsed: dict | None = None,
        j_min: float | None = None,
    ):
        self.config = config
        self._table = table
        self.j_star = j_star
        self.j_min = j_min
        """The least average reward of any policy (None: not known), the floor of intervals and bands."""
        self.stops = stops
        self.collapsed = collapsed or {}
        """{"method/seed": samples at which the run was flagged collapsed} (runs that never collapsed: absent)."""

    def _curve(self, method: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
        t = self._table
        m = (t["method"] == method) & (t["seed"] == seed)
        return t["samples"][m].astype(np.float64), t["J"][m] / self.j_star

    def samples_to(self, ratio: float) -> dict[tuple[str, int], float]:
        """{(method, seed): the first recorded sample count where exact J ≥ ratio · J*} (NaN: not reached)."""
        out = {}
        for method in self.config.methods:
            for seed in self.config.seeds:
                x, y = self._curve(method, seed)
                hit = np.flatnonzero(y >= ratio)
                out[(method, seed)] = float(x[hit[0]]) if len(hit) else math.nan
        return out

    def auc(self) -> dict[tuple[str, int], float]:
        """{(method, seed): the area under J/J* against samples, over the budget (trapezoids; 1 = J* from the
        start)}: one number for how fast and how far a run learnt."""
        out = {}
        for method in self.config.methods:
            for seed in self.config.seeds:
                x, y = self._curve(method, seed)
                if len(x) < 2:
                    out[(method, seed)] = math.nan
                    continue
                out[(method, seed)] = float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2) / (x[-1] - x[0]))
        return out

    def table(self) -> dict[str, np.ndarray]:
        """Equal-length arrays: method, seed, samples, iterations, J, grad_norm, eta, mean_reward, critic_error, tau_mix, wall_time, collapsed."""
        return self._table

    def final(self, method: str) -> np.ndarray:
        """Last recorded exact J of each seed of one method."""
        t = self._table
        out = []
        for seed in self.config.seeds:
            m = (t["method"] == method) & (t["seed"] == seed)
            if m.any():
                out.append(t["J"][m][-1])
        return np.asarray(out)

    def csv_text(self) -> str:
        t = self._table
        cols = list(t)
        lines = [",".join(cols)]
        lines += [",".join(_fmt(t[c][i]) for c in cols) for i in range(len(t["samples"]))]
        return "\n".join(lines) + "\n"

    def to_csv(self, path) -> None:
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.csv_text())


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "inf" if v == math.inf else repr(float(v))
    return str(v)


def warmup() -> None:
    """Compile (or load from numba's cache) the kernel and the recorded metrics with the types a real run
    uses: about 14 s the first time on a fresh machine, 0.4 s once cached."""
    tr = Trainer(TrainConfig(map="paper-6x6", seeds=(0,), budget=1_000, record_points=20, tau_points=1))
    tr.advance(1_000)


def train(config: TrainConfig, progress=None) -> Results:
    """Run an experiment to its budget. `progress(fraction)` is called now and then."""
    trainer = Trainer(config)
    total = config.budget * len(trainer.runs)
    chunk = max(config.budget // 20, 1)
    while not trainer.done:
        trainer.advance(chunk)
        if progress is not None:
            progress(trainer.samples() / total)
    return trainer.results()
