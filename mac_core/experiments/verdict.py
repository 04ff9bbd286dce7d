"""The verdict: which method is ahead at the samples per run reached so far, judged over the seeds.

A pure function of a trainer's table (see `Trainer.table`): at the largest sample count that every run
still training has reached, each seed's exact J(θ_t) is read off its records (linearly between them, as
the chart draws it), divided by J*, and each method gets the mean over its seeds with a 95% Student t
interval (n − 1 degrees of freedom), clipped to the values J/J* can take, [J_min/J*, 1] (J_min the least
average reward of any policy). The rule, stated on screen in `RULE`: one method is ahead when its
interval lies wholly above the other's; otherwise there is no clear difference ("yet" while the runs are
still training).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mac_core.learning.config import METHOD_LABELS as LABELS

from .stats import Interval, ahead, t_interval

RULE = (
    "At the samples per run every run has reached, each method's exact J(θ)/J* is averaged over its seeds, "
    "with a 95% Student t interval (n − 1 degrees of freedom), clipped to the values J/J* can take: from the "
    "least average reward of any policy, over J*, to 1 (no policy beats J*); clipping never changes which "
    "method is ahead. One method is **ahead** when its whole interval "
    "lies above the other's; when the intervals overlap, or there is only one seed (no interval), there is "
    "**no clear difference** (*yet*, while the runs are still training). (On a grid whose optimum J* is not positive, J itself is compared.)"
)
"""The verdict's rule, in words (the help text of the verdict on the Train page and in the report)."""


@dataclass(frozen=True)
class Estimate:
    """One method's J/J* over its seeds at a sample count: mean and 95% interval (low = high = mean for one seed)."""

    method: str
    n_seeds: int
    mean: float
    low: float
    high: float

    @property
    def has_interval(self) -> bool:
        return self.n_seeds > 1

    @property
    def interval(self) -> Interval:
        """The interval again, clipped where this one is (low and high need not be symmetric about the mean)."""
        return Interval(self.mean, max(self.mean - self.low, self.high - self.mean), self.n_seeds, self.low, self.high)

    def text(self) -> str:
        if not self.has_interval:
            return f"{self.mean:.3f} (one seed: no interval)"
        return f"{self.mean:.3f} (95% interval {self.low:.3f} to {self.high:.3f}, {self.n_seeds} seeds)"


@dataclass(frozen=True)
class Verdict:
    samples: int
    """Samples per run at which the methods are compared."""
    estimates: dict[str, Estimate]
    outcome: str
    """"mac", "vanilla", "none" (no clear difference) or "single" (one method only: nothing to compare)."""
    sentence: str
    unit: str = "J/J*"
    """What the estimates measure: J/J*, or J itself on a grid whose optimum J* is not positive."""
    seeds: dict[tuple[str, int], float] = field(default_factory=dict)
    """{(method, seed): the value averaged in `estimates`}; NaN for a run that stopped before `samples`."""


SENTENCES = {"mac": "MAC ahead", "vanilla": "vanilla ahead", "none": "no clear difference"}
"""The verdict's words, the same on every page, in the report and in the study's findings table."""
STILL = " yet"
"""Added to "no clear difference" while the runs are still training."""


def _value_at(x: np.ndarray, y: np.ndarray, at: float) -> float:
    return float(np.interp(at, x, y)) if len(x) > 1 else float(y[0])


def estimate(values, method: str, bounds: tuple[float, float] | None = None) -> Estimate:
    """Mean and 95% t interval of `values` (one per seed), clipped to `bounds` (floor, ceiling) if given."""
    i = t_interval(values, bounds)
    return Estimate(method, i.n, i.mean, i.low, i.high)


def verdict(
    table: dict,
    j_star: float,
    stopped: set[tuple[str, int]] | None = None,
    j_min: float | None = None,
    running: bool = False,
) -> Verdict | None:
    """The verdict at the samples per run that every run has reached (None for an empty table).

    `running`: the runs are still training (a finished comparison with no clear difference says so without
    "yet").

    `stopped` holds the (method, seed) of runs that stopped early (diverged): they do not hold the others
    back, and drop out of their method's seeds once the comparison passes their last record. `j_min`, the
    least average reward of any policy (`exact.gain_range`), is the intervals' floor (none if not given);
    J* is their ceiling.
    """
    stopped = stopped or set()
    # J/J* needs a positive optimum (a grid whose rewards are all ≤ 0 has J* ≤ 0): compare J itself there
    unit, scale = ("J/J*", j_star) if math.isfinite(j_star) and j_star > 0 else ("J", 1.0)
    floor = j_min / scale if j_min is not None and math.isfinite(j_min) else -math.inf
    bounds = (min(floor, j_star / scale), j_star / scale) if math.isfinite(j_star) else (floor, math.inf)
    methods = [m for m in ("mac", "vanilla") if np.any(table["method"] == m)]
    if not methods or not len(table["samples"]):
        return None
    series = {}
    for m in methods:
        sel_m = table["method"] == m
        for s in np.unique(table["seed"][sel_m]):
            sel = sel_m & (table["seed"] == s)
            series[(m, int(s))] = (table["samples"][sel].astype(float), table["J"][sel].astype(float))
    going = [x[-1] for key, (x, _) in series.items() if key not in stopped]
    at = min(going) if going else max(x[-1] for x, _ in series.values())
    estimates = {}
    # each seed's value, kept in the bounds (exact J can pass J* by rounding alone); NaN: stopped before `at`
    seeds = {
        key: min(max(_value_at(x, y, at) / scale, bounds[0]), bounds[1]) if x[-1] >= at else math.nan
        for key, (x, y) in series.items()
    }
    for m in methods:
        values = [v for (mm, _), v in seeds.items() if mm == m and not math.isnan(v)]
        if values:
            estimates[m] = estimate(values, m, bounds)
    if len(methods) == 1:
        only = estimates.get(methods[0])
        return Verdict(
            int(at),
            estimates,
            "single",
            f"only {LABELS[methods[0]]} is training: nothing to compare"
            + ("" if only is None else f" ({unit} = {only.text()})"),
            unit,
            seeds,
        )
    mac, van = estimates.get("mac"), estimates.get("vanilla")
    outcome = "none"
    if mac is not None and van is not None:
        outcome = {"a": "mac", "b": "vanilla", "none": "none"}[ahead(mac.interval, van.interval)]
    sentence = SENTENCES[outcome] + (STILL if running and outcome == "none" else "")
    if outcome == "none" and any(e is not None and not e.has_interval for e in (mac, van)):
        sentence += " (one seed: no interval to judge by)"
    return Verdict(int(at), estimates, outcome, sentence, unit, seeds)
