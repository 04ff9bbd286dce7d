"""The guided lessons, as data: each step says what its one click sets up, what to watch, and how to check it.

A step names a page, the grid and the session values that page's widgets read (their widget keys), and a
`check` that runs the very experiment the click sets up, headless and with the same seeds, and returns the
claims of the step's text as `Finding`s. The Lessons page shows the text and applies the setup; the tests
run every `check` and assert every finding holds, so a sentence on screen cannot drift from its data.

Lesson 3's trainings vary from seed to seed, so the numbers its texts quote (written m ± s) are not read off
the lesson's own three seeds: they are the mean and standard deviation of the same experiments on ten other
seeds, committed in `CALIBRATION_CSV` by `tools/calibrate_lessons.py`. The texts are made from those numbers,
and the checks ask that the lesson's seeds agree with them within a tolerance derived from their spread
(`Band.tolerance`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import MappingProxyType

import numpy as np

from mac_core.experiments import mixing as mx
from mac_core.experiments import mlmc_lab as lab
from mac_core.experiments import robustness, stats
from mac_core.experiments.study import GRIDS_C, ROBUSTNESS_CSV
from mac_core.experiments.sweep import STUDY_GRIDS
from mac_core.learning import estimators
from mac_core.learning.config import TrainConfig
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

from .robustness_report import times

PAGES = {
    "builder": "Grid builder",
    "mixing": "Mixing explorer",
    "mlmc": "MLMC estimator lab",
    "train": "Train & compare",
}
"""The pages a step can open (key -> title as in the navigation)."""


@dataclass(frozen=True)
class Finding:
    """One checked claim of a step: the sentence, whether it holds on the data, and the numbers seen."""

    claim: str
    holds: bool
    seen: str
    quoted: str = ""
    """The number as the step's text quotes it, when the claim is about a calibrated quantity (else empty)."""


@dataclass(frozen=True)
class Step:
    """One numbered step: a click that sets up an experiment on a page, and what to watch there."""

    title: str
    page: str
    """Key of `PAGES`."""
    setup: str
    """What the click sets up and what to press there (markdown)."""
    watch: str
    """What to watch: the claims, in words (markdown); every one is checked by `check`."""
    grid: GridSpec
    """The grid the page uses."""
    state: dict = field(default_factory=dict)
    """Session values for the page's widgets, by widget key."""
    train: TrainConfig | None = None
    """For the Train & compare page: the experiment every control is set to (then press Train)."""
    check: Callable[[Step], list[Finding]] | None = None
    """Runs the step's experiment and returns its claims checked on the data."""

    def findings(self) -> list[Finding]:
        return self.check(self) if self.check is not None else []


@dataclass(frozen=True)
class Lesson:
    title: str
    goal: str
    steps: tuple[Step, ...]


def _f(claim: str, holds, seen, quoted: str = "") -> Finding:
    return Finding(claim, bool(holds), str(seen), quoted)


# -- lesson 1: mixing ----------------------------------------------------------------------------------------
STICKY_WALL = GridSpec.from_text(
    "\n".join(["S....~...."] + [".....~...."] * 8 + [".....~...G"]), stick=0.9, name="sticky-wall"
)
"""The paper's open 10×10 grid with its middle column made of sticky cells (stick 0.9)."""


@cache
def _grid_facts(spec: GridSpec) -> mx.GridFacts:
    return mx.grid_facts(spec)


def _tau_uniform(spec: GridSpec) -> int | None:
    return _grid_facts(spec).tau_uniform


def _check_open_grid(step: Step) -> list[Finding]:
    g = _grid_facts(step.grid)
    return [
        _f("τ_mix(uniform) = 64", g.tau_uniform == 64, g.tau_uniform),
        _f("J(uniform) ≈ 0.0013", round(g.J_uniform, 4) == 0.0013, g.J_uniform),
        _f("J* = 1/18", abs(g.J_star - 1 / 18) < 1e-9, g.J_star),
        _f("the TV curve crosses 1/4 at t = 64", g.tv[g.tv_t >= 64][0] <= 0.25 < g.tv[g.tv_t < 64][-1], "curve"),
    ]


def _check_bottleneck(step: Step) -> list[Finding]:
    g, open_ = _grid_facts(step.grid), _grid_facts(PRESETS["paper-10x10"])
    return [
        _f("about 100 states, like the open 10×10", abs(g.n_states - 100) <= 2, g.n_states),
        _f("τ_mix(uniform) = 242", g.tau_uniform == 242, g.tau_uniform),
        _f("almost 4× the open grid's 64", 3.5 < g.tau_uniform / open_.tau_uniform < 4, g.tau_uniform / 64),
    ]


def _check_sticky(step: Step) -> list[Finding]:
    from dataclasses import replace

    taus = {p: _tau_uniform(replace(step.grid, stick=p)) for p in (0.0, 0.9, 0.95)}
    return [
        _f("τ_mix(uniform) = 112 at stick 0.9", taus[0.9] == 112, taus),
        _f("64 at stick 0 (the open grid)", taus[0.0] == 64 == _tau_uniform(PRESETS["paper-10x10"]), taus),
        _f("194 at stick 0.95", taus[0.95] == 194, taus),
    ]


@cache
def _beta_facts(spec: GridSpec, beta: float) -> mx.PolicyFacts:
    return mx.beta_sweep(TabularMDP.from_grid(spec), [beta])[0]


def _check_sharpen_falls(step: Step) -> list[Finding]:
    taus = [_beta_facts(step.grid, b).tau for b in (0.0, 1.0, 2.0)]
    js = [_beta_facts(step.grid, b).J for b in (0.0, 2.0)]
    return [
        _f("τ_mix 64 → 43 → 33 for β = 0, 1, 2", taus == [64, 43, 33], taus),
        _f("J rises from 0.0013 to 0.031", round(js[0], 4) == 0.0013 and round(js[1], 3) == 0.031, js),
    ]


def _check_sharpen_climbs(step: Step) -> list[Finding]:
    betas = (2.0, 3.0, 4.0, 5.0, 6.0)
    taus = [_beta_facts(step.grid, b).tau for b in betas]
    js = [_beta_facts(step.grid, b).J for b in betas]
    j_star = _grid_facts(step.grid).J_star
    return [
        _f("τ_mix 57 at β = 3, 128 at β = 4, 846 at β = 6", (taus[1], taus[2], taus[4]) == (57, 128, 846), taus),
        _f(
            "τ_mix climbs at every step of β from 2 to 6",
            all(a < b for a, b in zip(taus, taus[1:], strict=False)),
            taus,
        ),
        _f("J keeps rising", all(a < b for a, b in zip(js, js[1:], strict=False)), js),
        _f("J = 0.055 at β = 6, near J* = 0.0556", round(js[-1], 3) == 0.055 and js[-1] / j_star > 0.98, js[-1]),
    ]


PAPER_10 = PRESETS["paper-10x10"]
MIXING = Lesson(
    title="1. Mixing: how fast a chain forgets where it started",
    goal="What τ_mix measures, why bottlenecks and sticky cells mix slowly, and what sharpening a policy does to it.",
    steps=(
        Step(
            title="τ_mix on the paper's grid",
            page="builder",
            setup="Opens the **Grid builder** on the paper's open 10×10 grid (S top-left, G bottom-right).",
            watch=(
                "Under *Live facts*: the uniform random policy earns J ≈ 0.0013 per step, against J* = 1/18 for the "
                "best policy, and its chain needs **τ_mix = 64** steps before the state no longer remembers where it "
                "started. The curve below is the distance of Pᵗ(s,·) from the stationary law d, from the worst start "
                "s; τ_mix is where it crosses 1/4, at t = 64."
            ),
            grid=PAPER_10,
            check=_check_open_grid,
        ),
        Step(
            title="A bottleneck",
            page="builder",
            setup="Opens the Grid builder on *bottleneck*: two rooms joined only by a 3-cell corridor along the bottom.",
            watch=(
                "About as many states as the open 10×10 (about 100), but **τ_mix = 242**, almost 4× its 64: a random "
                "walk started in one room finds the corridor rarely, so for a long time its position still tells "
                "which room it started in."
            ),
            grid=PRESETS["bottleneck"],
            check=_check_bottleneck,
        ),
        Step(
            title="Sticky cells",
            page="builder",
            setup=(
                "Opens the Grid builder on the open 10×10 grid with its middle column made of sticky cells `~` "
                "(a move out of one fails with probability 0.9)."
            ),
            watch=(
                "Nothing is walled off, yet **τ_mix = 112** instead of 64: the chain crosses the sticky column "
                "rarely. Drag *Stick probability* to 0: back to 64, the open grid. Drag it to 0.95: 194."
            ),
            grid=STICKY_WALL,
            check=_check_sticky,
        ),
        Step(
            title="Sharpening first speeds mixing up",
            page="mixing",
            setup=(
                "Opens the **Mixing explorer** on paper-10x10 with β = 2. The policy π_β puts logit β on the move "
                "along a shortest path to the goal: β = 0 is the uniform random walk."
            ),
            watch=(
                "On this open grid τ_mix first **falls**: 64 at β = 0, 43 at β = 1, 33 at β = 2 (the *Mixing time "
                "as the policy sharpens* chart). A drift toward the goal carries every start to G and back to S "
                "sooner than a random walk does, so starts are forgotten sooner. J rises from 0.0013 to 0.031."
            ),
            grid=PAPER_10,
            state={"mix_grid": "paper-10x10", "beta": 2.0},
            check=_check_sharpen_falls,
        ),
        Step(
            title="…then a sharp policy mixes slowly",
            page="mixing",
            setup="Sets β = 6 on the Mixing explorer (paper-10x10).",
            watch=(
                "Past β = 2, τ_mix **climbs** at every step: 57 at β = 3, 128 at β = 4, 846 at β = 6, while J keeps "
                "rising, to 0.055 at β = 6, near J* = 0.0556. A near-deterministic policy goes round one loop "
                "S → … → G → S: the chain is nearly periodic, so the distance to d stays high for long (the TV "
                "curves below). So τ_mix depends on the policy, and a learner's policy changes it as it improves: "
                "first down, then up — the paper's reason not to assume one mixing time for every θ."
            ),
            grid=PAPER_10,
            state={"mix_grid": "paper-10x10", "beta": 6.0},
            check=_check_sharpen_climbs,
        ),
    ),
)


# -- lesson 2: the MLMC estimator ------------------------------------------------------------------------------
LAB_BASE = {"lab_policy": "sharpened", "lab_beta": 3.0, "lab_tmax": 256, "lab_seed": 0}


def _lab_step(title: str, setup: str, watch: str, check, start: str = "start", n: int = 5000) -> Step:
    """A step on the MLMC estimator lab: paper-10x10, `LAB_BASE`'s policy, rollouts from `start`, n estimates."""
    state = {**LAB_BASE, "lab_start": start, "lab_n": n}
    return Step(title=title, page="mlmc", setup=setup, watch=watch, grid=PAPER_10, state=state, check=check)


@cache
def _lab_run(spec: GridSpec, policy: str, beta: float, start: str, t_top: int, n: int, seed: int):
    """The MLMC lab page's computation for these widget values (see app_pages/mlmc.py)."""
    mdp = TabularMDP.from_grid(spec)
    theta = mx.sharpened_logits(mdp, beta) if policy == "sharpened" else np.zeros((mdp.n_states, mdp.n_actions))
    return lab.comparison(mdp, theta, t_top, n, seed, start="stationary" if start == "stationary" else mdp.start_state)


def lab_run(step: Step):
    """(sweep, exact means) of the MLMC lab for the step's widget values."""
    s = step.state
    return _lab_run(step.grid, s["lab_policy"], s["lab_beta"], s["lab_start"], s["lab_tmax"], s["lab_n"], s["lab_seed"])


def _series(sweep, name: str, attr: str) -> np.ndarray:
    return np.array([getattr(x, attr) for x in sweep[name]])


def _check_stationary(step: Step) -> list[Finding]:
    sweep, _ = lab_run(step)
    ratios = {name: _series(sweep, name, "grad_bias") / _series(sweep, name, "grad_noise") for name in sweep}
    worst = max(float(r.max()) for r in ratios.values())
    return [_f("every bias within 2× its noise floor, at every T_max", worst <= 2.0, f"worst ratio {worst:.2f}")]


def _check_from_start(step: Step) -> list[Finding]:
    sweep, _ = lab_run(step)
    t = np.array([x.t_max for x in sweep["level"]])
    level = _series(sweep, "level", "grad_bias")
    mlmc, mlmc_noise = _series(sweep, "paper", "grad_bias"), _series(sweep, "paper", "grad_noise")
    fixed, fixed_noise = _series(sweep, "fixed", "grad_bias"), _series(sweep, "fixed", "grad_noise")
    fixed_n = _series(sweep, "fixed", "cost")
    return [
        _f("average of T_max: bias 0.0053 at T_max 2", round(level[0], 4) == 0.0053, level[0]),
        _f("… below 0.0001 at T_max 256", t[-1] == 256 and level[-1] < 1e-4, level[-1]),
        _f(
            "MLMC within 1.5× its noise floor from T_max 32 on",
            np.all((mlmc / mlmc_noise)[t >= 32] <= 1.5),
            mlmc / mlmc_noise,
        ),
        _f("MLMC's bias at T_max 2 above 3× its noise floor", mlmc[0] > 3 * mlmc_noise[0], mlmc[0] / mlmc_noise[0]),
        _f("fixed N = log₂T_max, at most 8", np.array_equal(fixed_n, np.log2(t)), fixed_n),
        _f(
            "fixed-N bias > 10× its noise floor at T_max 256",
            fixed[-1] > 10 * fixed_noise[-1],
            fixed[-1] / fixed_noise[-1],
        ),
    ]


def _check_cost(step: Step) -> list[Finding]:
    sweep, _ = lab_run(step)
    t = np.array([x.t_max for x in sweep["level"]])
    level, mlmc = _series(sweep, "level", "cost"), _series(sweep, "paper", "cost")
    expected = np.array([estimators.expected_rollout_length("paper", int(x)) for x in t])
    return [
        _f("the average of T_max costs T_max samples", np.array_equal(level, t), level),
        _f("MLMC costs about log₂T_max (within 10%)", np.all(np.abs(mlmc / np.log2(t) - 1) < 0.1 + 1 / t), mlmc),
        _f("≈ 8 at T_max 256", round(mlmc[-1]) == 8, mlmc[-1]),
        _f("exact E[N] = log₂T_max + 1/T_max", np.allclose(expected, np.log2(t) + 1 / t), expected),
        _f("sampled cost matches the exact E[N] within 5%", np.all(np.abs(mlmc / expected - 1) < 0.05), expected),
    ]


def _check_variance(step: Step) -> list[Finding]:
    sweep, _ = lab_run(step)
    mlmc, level = _series(sweep, "paper", "grad_variance"), _series(sweep, "level", "grad_variance")
    return [
        _f("MLMC's variance grows at every doubling of T_max", np.all(np.diff(mlmc) > 0), mlmc),
        _f("… about 14× from T_max 2 to 256", 12 <= mlmc[-1] / mlmc[0] <= 16, mlmc[-1] / mlmc[0]),
        _f("the average of T_max: falls at every doubling", np.all(np.diff(level) < 0), level),
        _f("… more than 50× less from T_max 2 to 256", level[0] / level[-1] > 50, level[0] / level[-1]),
    ]


def _check_prop31(step: Step) -> list[Finding]:
    _, means = lab_run(step)
    mdp = TabularMDP.from_grid(step.grid)
    uniform = lab.exact_reward_means(mdp, np.zeros((mdp.n_states, mdp.n_actions)), 64, mdp.start_state)
    gap_paper = max(abs(m["paper"] - m["level"]) for m in means.values())
    return [
        _f("E[MLMC paper] = E[average of T_max] at every T_max", gap_paper < 1e-12, gap_paper),
        _f(
            "reference code: 0.031957 against 0.030958 at T_max 32",
            (round(means[32]["reference-code"], 6), round(means[32]["level"], 6)) == (0.031957, 0.030958),
            means[32],
        ),
        _f(
            "every expectation is 0 up to T_max 16",
            all(abs(v) < 1e-15 for t, m in means.items() if t <= 16 for k, v in m.items() if k != "J"),
            "exact",
        ),
        _f("the goal is 18 steps from S", step.grid.shortest_path() == 18, step.grid.shortest_path()),
        _f(
            "uniform policy from S: the average of 64 samples expects 0.00013 against J = 0.0013",
            (round(uniform["level"], 5), round(uniform["J"], 4)) == (0.00013, 0.0013),
            uniform,
        ),
    ]


MLMC = Lesson(
    title="2. The MLMC estimator: bias, variance and cost against T_max",
    goal=(
        "Why MLMC mixes long and short rollouts: it has the bias of an average of T_max samples at a cost of about "
        "log₂T_max samples — Proposition 3.1, seen exactly."
    ),
    steps=(
        _lab_step(
            title="From the stationary law nothing is biased",
            setup=(
                "Opens the **MLMC estimator lab** on paper-10x10 with the policy sharpened toward the goal (β = 3), "
                "rollouts started from the stationary law d_θ, T_max from 2 to 256, 2,000 estimates a point. "
                "Press **Run the comparison** (a few seconds)."
            ),
            watch=(
                "On the bias chart every estimator sits on its dotted noise floor (within 2× of it) at every T_max. "
                "A rollout started from d_θ is stationary from its first sample, so every average of its terms — "
                "short, long or MLMC — has the right mean. Bias only comes from starting somewhere else."
            ),
            start="stationary",
            n=2000,
            check=_check_stationary,
        ),
        _lab_step(
            title="From S, short rollouts are biased",
            setup="Same policy, but every rollout starts at the start cell S; 5,000 estimates a point. Press **Run the comparison**.",
            watch=(
                "The goal is 18 steps from S. The average of T_max samples loses its bias as T_max grows: 0.0053 at "
                "T_max 2, below 0.0001 at 256. MLMC (paper) follows it down until it meets its noise floor (from "
                "T_max 32 on it is within 1.5× of it). The fixed-N average of vanilla AC (N = log₂T_max, so at most "
                "8 samples) stays biased: at T_max 256 its bias is still more than 10× its noise floor."
            ),
            check=_check_from_start,
        ),
        _lab_step(
            title="What it costs",
            setup="The same comparison (press **Run the comparison** if the charts are not there).",
            watch=(
                "The cost chart: the average of T_max samples costs T_max samples (256 at the right), MLMC about "
                "log₂T_max (≈ 8 at T_max 256), its exact mean E[N] = log₂T_max + 1/T_max. MLMC buys the long "
                "average's mean for the price of a short rollout: a level j ~ Geom(1/2) gives a rollout of 2ʲ "
                "samples, long ones rarely."
            ),
            check=_check_cost,
        ),
        _lab_step(
            title="…and its price: variance",
            setup="The same comparison.",
            watch=(
                "The variance chart: MLMC's variance grows at every doubling of T_max (about 14× from T_max 2 to "
                "256), because a rare long rollout is weighted by 2ʲ; the average of T_max samples gets *less* noisy "
                "(more than 50× less). A larger T_max buys MLMC less bias with more noise."
            ),
            check=_check_variance,
        ),
        _lab_step(
            title="Proposition 3.1, exactly",
            setup="The same comparison; scroll to *Proposition 3.1, seen exactly*.",
            watch=(
                "The table computes each estimator's expectation from the powers of P_θ, without sampling. "
                "E[MLMC paper] equals E[average of T_max] at every T_max; the authors' reference-code variant does "
                "not (0.031957 against 0.030958 at T_max 32). Up to T_max 16 every expectation is 0: no rollout "
                "that short reaches the goal, 18 steps from S. The uniform policy wanders: from S even the average "
                "of 64 samples expects only a tenth of J (0.00013 against 0.0013), so every estimator sees almost "
                "nothing — that is why this lesson sharpens the policy first."
            ),
            check=_check_prop31,
        ),
    ),
)


# -- lesson 3: the paper's claim --------------------------------------------------------------------------------
def _train_config(map_: str, t_max: int, lr: float, budget: int, rollout_start: str, **kw) -> TrainConfig:
    return TrainConfig(
        map=map_,
        method="both",
        t_max=t_max,
        lr_actor=lr,
        lr_critic=lr,
        lr_reward=lr,
        budget=budget,
        rollout_start=rollout_start,
        seeds=(0, 1, 2),
        record_points=100,
        **kw,
    )


CONTINUE_6 = _train_config("paper-6x6", 16, 0.05, 1_000_000, "continue")
RESTART_10 = _train_config("paper-10x10", 256, 0.05, 2_000_000, "restart")
ONE_SETTING = _train_config(
    STUDY_GRIDS["side-room-8x6"], 16, 0.1, 300_000, "restart", vanilla_rollout=64, lr_vanilla=0.5
)
"""The settings each method is given for every grid of the study's part C when τ_mix is unknown (restart), on one
of those grids."""
CLAIM_CONFIGS = (
    ("continue-6", CONTINUE_6),
    ("restart-6", CONTINUE_6.replace(rollout_start="restart")),
    ("restart-10", RESTART_10),
    ("long-vanilla-10", RESTART_10.replace(vanilla_rollout=64)),
    ("continue-10", RESTART_10.replace(rollout_start="continue")),
    ("episodes-6", CONTINUE_6.replace(episode_length=200)),
    ("one-setting", ONE_SETTING),
)
"""Lesson 3's experiments, one a step and in its order, by the name their calibration is kept under."""

CALIBRATION_CSV = Path(__file__).resolve().parents[1] / "data" / "lesson_calibration.csv"
"""Lesson 3's experiments trained once more on seeds the lesson does not use (100 to 109): one row per experiment
and seed with each method's final J/J* and the updates it made, and the config that ran. The numbers the step
texts quote are this file's means and standard deviations; the checks ask that the lesson's own three seeds
agree with them. Made, and remade whenever one of `CLAIM_CONFIGS` changes, by `python tools/calibrate_lessons.py`
(a few minutes); the lesson tests only read it."""


@dataclass(frozen=True)
class Band:
    """A quantity of one experiment over the calibration seeds: its mean and seed-to-seed standard deviation."""

    what: str
    mean: float
    sd: float
    n: int

    @classmethod
    def of(cls, what: str, values) -> Band:
        v = np.asarray(values, dtype=float)
        return cls(what, float(v.mean()), float(v.std(ddof=1)), len(v))

    def num(self, x: float) -> str:
        """`x` to the decimal of the sd's first digit (at least 2 decimals, at most 6)."""
        decimals = 2 if self.sd <= 0 else min(max(2, -math.floor(math.log10(self.sd))), 6)
        return f"{x:.{decimals}f}"

    def quote(self) -> str:
        """How the step texts quote it: mean ± standard deviation over the calibration seeds."""
        return f"{self.num(self.mean)} ± {self.num(self.sd)}"

    def tolerance(self, n_other: int) -> float:
        """The half-width within which the mean of `n_other` further seeds lies with 95% probability when they
        behave like the calibration's: t₀.₉₇₅,ₙ₋₁ · sd · √(1/n + 1/n_other), the standard errors of both means
        combined. The sd is the calibration's (n seeds, n − 1 degrees of freedom): three seeds estimate it too
        poorly to set a tolerance with."""
        return stats.t_quantile(self.n - 1) * self.sd * math.sqrt(1 / self.n + 1 / n_other)

    def agrees(self, values, unit: str = " J*") -> Finding:
        """The claim that the lesson's seeds' mean agrees with the calibration's (see `tolerance`)."""
        v = np.asarray(values, dtype=float)
        tol = self.tolerance(len(v))
        return _f(
            f"{self.what}: {self.quote()}{unit} on the {self.n} calibration seeds; "
            f"the lesson's {len(v)} seeds' mean within ±{self.num(tol)} of it",
            abs(v.mean() - self.mean) <= tol,
            f"lesson mean {v.mean():.4f}, calibration {self.mean:.4f} ± {tol:.4f}",
            self.quote(),
        )


@dataclass(frozen=True)
class Calibration:
    """One of `CLAIM_CONFIGS` trained on the calibration seeds: final J/J* and updates per seed and method."""

    name: str
    config: TrainConfig
    """The config that ran: the lesson's, with the calibration seeds."""
    final: Mapping[str, np.ndarray]
    """{method: final J/J* per seed, in `config.seeds` order} (read-only)"""
    updates: Mapping[str, np.ndarray]
    """{method: updates made per seed} (read-only)"""


def _frozen(values) -> np.ndarray:
    a = np.array(values)
    a.setflags(write=False)
    return a


@cache
def _calibrations(path: Path) -> tuple[Calibration, ...]:
    with open(path, encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for name in dict.fromkeys(r["step"] for r in rows):
        mine = [r for r in rows if r["step"] == name]
        config = TrainConfig.from_json(mine[0]["config"])
        final = {m: _frozen([float(r[m]) for r in mine]) for m in config.methods}
        updates = {m: _frozen([int(r[f"{m}_updates"]) for r in mine]) for m in config.methods}
        out.append(Calibration(name, config, MappingProxyType(final), MappingProxyType(updates)))
    return tuple(out)


def calibration(name: str) -> Calibration:
    """The calibration of the lesson-3 experiment `name` (a key of `CLAIM_CONFIGS`), as committed."""
    found = [c for c in _calibrations(CALIBRATION_CSV) if c.name == name]
    if not found:
        raise LookupError(f"{CALIBRATION_CSV.name}: no rows for {name!r}; run python tools/calibrate_lessons.py")
    return found[0]


def _calibration_of(step: Step) -> tuple[Calibration, Finding]:
    """The step's calibration, and the claim that it was made with the step's experiment on other seeds."""
    name = next(n for n, c in CLAIM_CONFIGS if c == step.train)
    cal = calibration(name)
    same = cal.config == step.train.replace(seeds=cal.config.seeds)
    apart = not set(cal.config.seeds) & set(step.train.seeds)
    return cal, _f(
        f"the calibration ran this experiment on seeds {cal.config.seeds[0]}–{cal.config.seeds[-1]}, "
        "none of the lesson's (else: python tools/calibrate_lessons.py)",
        same and apart,
        cal.config.seeds,
    )


def _calibration_verdict(cal: Calibration, outcome: str) -> Finding:
    """The verdict's rule (`stats.ahead` of the final J/J* intervals) on the calibration seeds."""
    from mac_core.experiments.verdict import SENTENCES

    a = stats.ahead(stats.t_interval(cal.final["mac"]), stats.t_interval(cal.final["vanilla"]))
    seen = {"a": "mac", "b": "vanilla", "none": "none"}[a]
    return _f(
        f"the verdict's rule on the {len(cal.config.seeds)} calibration seeds: '{SENTENCES[outcome]}'",
        seen == outcome,
        SENTENCES[seen],
    )


def _at_least(what: str, threshold: float, lesson, cal) -> Finding:
    """A threshold claim, on the lesson's seeds and on the calibration's."""
    lo, lo_cal = float(np.min(lesson)), float(np.min(cal))
    return _f(
        f"{what} ≥ {threshold:g} J* on every seed, the lesson's and the calibration's",
        min(lo, lo_cal) >= threshold,
        f"least {lo:.4f} (lesson), {lo_cal:.4f} (calibration)",
    )


def _train_step(title: str, setup: str, watch: str, train: TrainConfig, check) -> Step:
    """A step on Train & compare: every control set to `train`, on its grid."""
    return Step(title=title, page="train", setup=setup, watch=watch, grid=train.grid_spec(), train=train, check=check)


@cache
def _train(cfg: TrainConfig):
    from mac_core.learning.trainer import train

    return train(cfg)


def train_run(step: Step):
    """The Results of the step's experiment (what pressing Train on the page it opens runs)."""
    return _train(step.train)


def _ratios(step: Step) -> tuple[np.ndarray, np.ndarray, float]:
    r = train_run(step)
    return r.final("mac") / r.j_star, r.final("vanilla") / r.j_star, r.j_star


def _updates(step: Step, method: str) -> np.ndarray:
    """The iterations (updates) each seed of `method` made by its last record."""
    t = train_run(step).table()
    sel = t["method"] == method
    return np.array([t["iterations"][sel & (t["seed"] == s)][-1] for s in np.unique(t["seed"][sel])])


def _uniform_ratio(step: Step) -> float:
    mdp = TabularMDP.from_grid(step.grid)
    return exact.average_reward(mdp, exact.uniform_policy(mdp)) / exact.optimal_average_reward(mdp)[0]


def _vanilla_flat_at_uniform(step: Step, cal: Calibration) -> Finding:
    r = train_run(step)
    t = r.table()
    j = t["J"][t["method"] == "vanilla"] / r.j_star
    u = _uniform_ratio(step)
    return _f(
        f"vanilla stays at the uniform policy's {u:.3f} J* on every seed, all along (and ends there on the "
        "calibration's)",
        np.allclose(j, u, rtol=1e-9, atol=0) and np.allclose(cal.final["vanilla"], u, rtol=1e-9, atol=0),
        (j.min(), j.max()),
    )


def _verdict_reads(step: Step, outcome: str) -> Finding:
    """The Train page's verdict at the end of the run (the same function on the same table)."""
    from mac_core.experiments.verdict import SENTENCES, verdict

    r = train_run(step)
    stopped = {(k.split("/")[0], int(k.split("/")[1])) for k, why in r.stops.items() if why}
    v = verdict(r.table(), r.j_star, stopped, r.j_min)
    return _f(f"the verdict at the end reads '{SENTENCES[outcome]}'", v.outcome == outcome, v.sentence)


def _vanilla_n(step: Step) -> int:
    return step.train.learner("vanilla").rollout


# the bands the texts quote and the checks test, one function each so that both read the same numbers
def _gap_band(name: str) -> Band:
    cal = calibration(name)
    return Band.of("MAC's final J/J* minus vanilla's, seed by seed", cal.final["mac"] - cal.final["vanilla"])


def _mac_band(name: str) -> Band:
    return Band.of("MAC's final J/J*", calibration(name).final["mac"])


def _vanilla_band(name: str) -> Band:
    return Band.of("vanilla's final J/J*", calibration(name).final["vanilla"])


def _rollout_band(name: str) -> Band:
    cal = calibration(name)
    return Band.of("MAC's samples per update", cal.config.budget / cal.updates["mac"])


def _spread(name: str) -> str:
    """MAC's and vanilla's seed-to-seed standard deviations on the calibration, as the text quotes them."""
    mac, van = _mac_band(name), _vanilla_band(name)
    return f"{mac.num(mac.sd)} against {van.num(van.sd)}"


def _check_continue_6(step: Step) -> list[Finding]:
    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    return [
        made,
        _at_least("both methods", 0.96, np.r_[mac, van], np.r_[cal.final["mac"], cal.final["vanilla"]]),
        _gap_band(cal.name).agrees(mac - van),
        _f("vanilla's N = 4", _vanilla_n(step) == 4, _vanilla_n(step)),
        _verdict_reads(step, "none"),
        _calibration_verdict(cal, "none"),
    ]


def _check_restart_6(step: Step) -> list[Finding]:
    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    p = estimators.level_probabilities("paper", step.train.t_max)
    return [
        made,
        _vanilla_flat_at_uniform(step, cal),
        _f("0.047 J*: the uniform policy's value", round(_uniform_ratio(step), 3) == 0.047, _uniform_ratio(step)),
        _at_least("MAC", 0.95, mac, cal.final["mac"]),
        _f(
            "the goal is 10 steps from S, vanilla's rollouts 4",
            (step.grid.shortest_path(), _vanilla_n(step)) == (10, 4),
            "path",
        ),
        _f("one MAC rollout in 16 has 16 samples", p[-1] == 1 / 16 and estimators.max_rollout(16) == 16, p),
        _verdict_reads(step, "mac"),
        _calibration_verdict(cal, "mac"),
    ]


def _check_restart_10(step: Step) -> list[Finding]:
    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    return [
        made,
        _mac_band(cal.name).agrees(mac),
        _vanilla_flat_at_uniform(step, cal),
        _f("0.024 J*: the uniform policy's value", round(_uniform_ratio(step), 3) == 0.024, _uniform_ratio(step)),
        _f(
            "vanilla's N = 8 (auto), the goal 18 steps from S",
            (_vanilla_n(step), step.grid.shortest_path()) == (8, 18),
            "N",
        ),
        _verdict_reads(step, "mac"),
        _calibration_verdict(cal, "mac"),
    ]


def _expected_rollout(step: Step) -> float:
    return estimators.expected_rollout_length("paper", step.train.t_max)


def _check_long_vanilla(step: Step) -> list[Finding]:
    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    u = _uniform_ratio(step)
    mac_updates, van_updates = _updates(step, "mac"), _updates(step, "vanilla")
    rollouts = _rollout_band(cal.name)
    cal_n = stats.t_interval(cal.config.budget / cal.updates["mac"])
    e_n = _expected_rollout(step)
    return [
        made,
        _f(
            "vanilla moves off the uniform policy on every seed, the lesson's and the calibration's",
            min(van.min(), cal.final["vanilla"].min()) > u * 1.01,
            (van, u),
        ),
        _vanilla_band(cal.name).agrees(van),
        _mac_band(cal.name).agrees(mac),
        _f(
            "vanilla made 31,250 updates of 64 samples on every seed",
            np.all(np.abs(van_updates - 31_250) <= 1),
            van_updates,
        ),
        rollouts.agrees(step.train.budget / mac_updates, unit=" samples"),
        _f(
            f"E[N] = log₂T_max + 1/T_max = {e_n:.3f} lies in the calibration's 95% interval of the samples per update",
            cal_n.low <= e_n <= cal_n.high,
            f"{cal_n.mean:.4f} ± {cal_n.half:.4f}",
        ),
        _verdict_reads(step, "mac"),
        _calibration_verdict(cal, "mac"),
    ]


def _lead_below_restart(cal: Calibration) -> Finding:
    """MAC's lead over vanilla on a continuing chain is below its lead from S (the 10×10 grid, step 3)."""
    here, restart = _gap_band(cal.name), _gap_band("restart-10")
    gap = {n: calibration(n).final["mac"] - calibration(n).final["vanilla"] for n in (cal.name, "restart-10")}
    below = stats.ahead(stats.t_interval(gap["restart-10"]), stats.t_interval(gap[cal.name])) == "a"
    return _f(
        f"MAC's lead {here.quote()} J* lies below its lead from S, {restart.quote()} J* (95% intervals apart, "
        "calibration seeds)",
        below,
        (here.mean, restart.mean),
        f"{here.quote()} J* seed by seed, is far below its {restart.quote()}",
    )


def _check_continue_10(step: Step) -> list[Finding]:
    from scipy.stats import f as f_dist

    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    n_mac, n_van = len(cal.final["mac"]), len(cal.final["vanilla"])
    f_crit = float(f_dist.ppf(0.975, n_mac - 1, n_van - 1))
    var_ratio = float(np.var(cal.final["mac"], ddof=1) / np.var(cal.final["vanilla"], ddof=1))
    return [
        made,
        _mac_band(cal.name).agrees(mac),
        _vanilla_band(cal.name).agrees(van),
        _f(
            f"MAC's seeds spread wider than vanilla's (sd {_spread(cal.name)} on the calibration): there the ratio "
            f"of their variances exceeds F₀.₉₇₅({n_mac - 1}, {n_van - 1}) = {f_crit:.2f}, and on the lesson's seeds "
            "MAC's sd is the larger too",
            var_ratio > f_crit and np.std(mac, ddof=1) > np.std(van, ddof=1),
            f"variance ratio {var_ratio:.0f}; lesson sd {np.std(mac, ddof=1):.4f} against {np.std(van, ddof=1):.4f}",
            _spread(cal.name),
        ),
        _verdict_reads(step, "none"),
        _calibration_verdict(cal, "mac"),
        _lead_below_restart(cal),
    ]


def _check_episodes_6(step: Step) -> list[Finding]:
    mac, van, _ = _ratios(step)
    cal, made = _calibration_of(step)
    return [
        made,
        _at_least("vanilla", 0.95, van, cal.final["vanilla"]),
        _mac_band(cal.name).agrees(mac),
        _verdict_reads(step, "vanilla"),
        _calibration_verdict(cal, "vanilla"),
    ]


@cache
def _robust() -> tuple[dict, ...]:
    return tuple(robustness.read_table(str(ROBUSTNESS_CSV)))


def _chosen(method: str, formulation: str) -> dict:
    """The fixed setting the study gives `method` in `formulation` (its row of robustness.csv)."""
    rows = [r for r in _robust() if (r["method"], r["formulation"], r["chosen"]) == (method, formulation, "yes")]
    return rows[0] if rows else {"setting": "?", "lr": "nan", "geomean_vs_any": "nan", "worst_vs_any": "nan"}


def _cost(method: str, formulation: str) -> str:
    r = _chosen(method, formulation)
    return f"{times(float(r['geomean_vs_any']))} the best on average (worst grid {times(float(r['worst_vs_any']))})"


def _samples_to_90(step: Step) -> dict[str, np.ndarray]:
    s = train_run(step).samples_to(0.9)
    return {m: np.array([s[(m, seed)] for seed in step.train.seeds]) for m in ("mac", "vanilla")}


def _check_one_setting(step: Step) -> list[Finding]:
    cal, made = _calibration_of(step)
    reach = _samples_to_90(step)
    cfg = step.train
    chosen = {m: _chosen(m, "restart") for m in ("mac", "vanilla")}
    return [
        made,
        _f(
            "the study gives MAC T_max 16 at step 0.1 and vanilla N 64 at step 0.5 for every grid (restart)",
            (chosen["mac"]["setting"], float(chosen["mac"]["lr"]), chosen["vanilla"]["setting"])
            == (f"T_max {cfg.t_max}", cfg.lr_actor, f"N {cfg.vanilla_rollout}")
            and float(chosen["vanilla"]["lr"]) == cfg.lr_vanilla,
            {m: (r["setting"], r["lr"]) for m, r in chosen.items()},
        ),
        _f("the goal is 5 steps from S", step.grid.shortest_path() == 5, step.grid.shortest_path()),
        _f(
            "the side room makes the chain mix slowly: τ_mix of the uniform policy over 3× paper-6x6's",
            _tau_uniform(step.grid) > 3 * _tau_uniform(PRESETS["paper-6x6"]),
            (_tau_uniform(step.grid), _tau_uniform(PRESETS["paper-6x6"])),
        ),
        _f(
            "MAC's rollouts average about 4 samples, vanilla's 64",
            round(estimators.expected_rollout_length(cfg.mlmc_variant, cfg.t_max)) == 4 and cfg.vanilla_rollout == 64,
            estimators.expected_rollout_length(cfg.mlmc_variant, cfg.t_max),
        ),
        _f(
            "MAC reaches 0.9 J* at least twice as fast as vanilla on every seed",
            bool(np.all(2 * reach["mac"] <= reach["vanilla"])),
            {m: v.tolist() for m, v in reach.items()},
        ),
        _f(
            "over the study's grids, MAC's one T_max is the safer choice when every rollout starts from S",
            (robustness.safer(list(_robust()), "restart") or {}).get("outcome") == "mac",
            _cost("mac", "restart") + " vs " + _cost("vanilla", "restart"),
        ),
        _f(
            "… and vanilla's one N the safer choice with a continuing chain",
            (robustness.safer(list(_robust()), "continue") or {}).get("outcome") == "vanilla",
            _cost("mac", "continue") + " vs " + _cost("vanilla", "continue"),
        ),
    ]


CLAIM = Lesson(
    title="3. The paper's claim: when MAC beats vanilla actor-critic, and when it does not",
    goal=(
        "The same learners, step sizes and budgets, with one setting changed: whether a rollout continues "
        "the chain where the last one ended (the paper's formulation), restarts at S, or runs in episodes. "
        "A number quoted as m ± s is the mean ± the seed-to-seed standard deviation of the same experiment on ten "
        "other seeds (100 to 109); your three seeds should land near m, within the spread s allows."
    ),
    steps=(
        _train_step(
            title="The paper's formulation: one continuing chain",
            setup=(
                "Opens **Train & compare** on paper-6x6: both methods, T_max 16 (vanilla's N = 4), all step sizes "
                "0.05, 1M samples per run, 3 seeds, *Rollouts start: where the last ended*. Press **Train** (a few "
                "seconds)."
            ),
            watch=(
                "Both methods end at 0.96 J* or more on every seed; MAC's final J minus vanilla's is "
                f"{_gap_band('continue-6').quote()} J* seed by seed, no difference to speak of, and the verdict "
                "above the chart ends at *no clear difference*. Each rollout starts where the last one ended, "
                "so vanilla's short rollouts still walk the whole grid over time and pass the goal."
            ),
            train=CLAIM_CONFIGS[0][1],
            check=_check_continue_6,
        ),
        _train_step(
            title="Every rollout from S",
            setup="The same experiment with *Rollouts start: at S, every time*. Press **Train**.",
            watch=(
                "Vanilla's J stays flat at the uniform policy's value, 0.047 J*, on every seed: the goal is 10 steps "
                "from S and its rollouts are 4 samples long, so it never sees a reward and every estimate is 0. MAC "
                "reaches 0.95 J* or more: one rollout in 16 has level j = 4, 16 samples, long enough to reach the goal. "
                "The verdict: *MAC ahead*."
            ),
            train=CLAIM_CONFIGS[1][1],
            check=_check_restart_6,
        ),
        _train_step(
            title="The 10×10 grid, from S",
            setup=(
                "Opens Train & compare on paper-10x10: T_max 256 (vanilla's N = 8, auto), step sizes 0.05, 2M "
                "samples per run, 3 seeds, every rollout from S. Press **Train**."
            ),
            watch=(
                f"MAC reaches {_mac_band('restart-10').quote()} J* by 2M samples; vanilla stays at the uniform "
                "policy's 0.024 J*: the goal is 18 steps from S, and 8-sample rollouts never get there. "
                "The verdict: *MAC ahead*."
            ),
            train=CLAIM_CONFIGS[2][1],
            check=_check_restart_10,
        ),
        _train_step(
            title="Longer vanilla rollouts do not rescue it",
            setup="The same, with *Vanilla rollout N* = 64. Press **Train**.",
            watch=(
                "Now vanilla's rollouts can reach the goal and its J moves off the uniform policy's, barely: it ends "
                f"at {_vanilla_band('long-vanilla-10').quote()} J*: each update costs 64 samples, so 2M samples "
                f"are only 31,250 updates. MAC's rollouts average {_rollout_band('long-vanilla-10').quote()} "
                "samples (E[N] = log₂T_max + 1/T_max, about 250,000 updates), yet its rare long ones reach the goal; "
                f"it ends at {_mac_band('long-vanilla-10').quote()} J* again. The verdict: *MAC ahead*."
            ),
            train=CLAIM_CONFIGS[3][1],
            check=_check_long_vanilla,
        ),
        _train_step(
            title="Back to a continuing chain",
            setup="The 10×10 experiment of step 3 with *Rollouts start: where the last ended*. Press **Train**.",
            watch=(
                f"Vanilla ends at {_vanilla_band('continue-10').quote()} J*, MAC at "
                f"{_mac_band('continue-10').quote()}: MAC's seeds spread far wider than vanilla's "
                f"(sd {_spread('continue-10')}), and with three seeds the verdict ends at *no clear difference*. "
                "Ten seeds do call MAC ahead here too, but by little: its lead, "
                f"{_gap_band('continue-10').quote()} J* seed by seed, is far below its "
                f"{_gap_band('restart-10').quote()} J* when every rollout has to start from S (step 3). MAC's large advantage belongs to a simulator that can only be reset, not "
                "to the paper's own continuing formulation."
            ),
            train=CLAIM_CONFIGS[4][1],
            check=_check_continue_10,
        ),
        _train_step(
            title="Episodes, as the authors' code ran them",
            setup=(
                "The 6×6 experiment of step 1 (rollouts continue) with *Episode length* 200: an episode ends at the "
                "goal or after 200 samples, a rollout is cut where its episode ends, and a timed-out episode "
                "restarts at S. Press **Train**."
            ),
            watch=(
                "This third formulation does not give MAC the advantage either: at these settings vanilla ends at "
                f"0.95 J* or more on every seed and MAC at {_mac_band('episodes-6').quote()} J*; the verdict reads "
                "*vanilla ahead*. Which method wins depends on how the samples are gathered, not only on the "
                "estimator."
            ),
            train=CLAIM_CONFIGS[5][1],
            check=_check_episodes_6,
        ),
        _train_step(
            title="One setting for every grid, τ_mix unknown",
            setup=(
                f"Opens Train & compare on {ONE_SETTING.grid_spec().name} (the goal 5 steps from S, and a room "
                f"behind a door that makes the chain mix slowly: τ_mix of the uniform policy "
                f"{_tau_uniform(ONE_SETTING.grid_spec())}, against {_tau_uniform(PRESETS['paper-6x6'])} on "
                f"paper-6x6), every rollout from S: MAC with T_max {ONE_SETTING.t_max} at step size "
                f"{ONE_SETTING.lr_actor:g}, vanilla with N = {ONE_SETTING.vanilla_rollout} at step size "
                f"{ONE_SETTING.lr_vanilla:g}, {ONE_SETTING.budget:,} samples per run, {len(ONE_SETTING.seeds)} "
                "seeds. Press **Train**."
            ),
            watch=(
                "These are the settings each method is given when τ_mix is unknown: one setting for all "
                f"{len(GRIDS_C)} grids of the study's part C, chosen on the tuning seeds (Findings page, *One setting "
                "for every grid*). Here MAC reaches 0.9 J* at least twice as fast as vanilla on every "
                f"seed: vanilla's {ONE_SETTING.vanilla_rollout}-sample rollouts, which grids with a far goal need, "
                f"cost {ONE_SETTING.vanilla_rollout} samples an update where MAC's average "
                f"{estimators.expected_rollout_length(ONE_SETTING.mlmc_variant, ONE_SETTING.t_max):.1f}. Over "
                "those grids, MAC's one T_max costs "
                f"{_cost('mac', 'restart')}, vanilla's one N {_cost('vanilla', 'restart')}: when every rollout "
                "starts from S, MAC is the safer choice. With a continuing chain it is the other way round: "
                f"vanilla's one N costs {_cost('vanilla', 'continue')}, MAC's one T_max "
                f"{_cost('mac', 'continue')}."
            ),
            train=CLAIM_CONFIGS[6][1],
            check=_check_one_setting,
        ),
    ),
)


LESSONS: tuple[Lesson, ...] = (MIXING, MLMC, CLAIM)
"""Every lesson, in order."""


def all_steps() -> list[tuple[int, int, Step]]:
    """(lesson index, step index, step) for every step of every lesson."""
    return [(i, k, s) for i, lesson in enumerate(LESSONS) for k, s in enumerate(lesson.steps)]
