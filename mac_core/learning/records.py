"""A run's records: what is recorded at a record point, and the guard every record passes.

`Records.add(row, j_star)` keeps a run's table honest: it flags the run collapsed from the record where
`collapse_rule` first holds, and refuses a record whose metrics are not finite (the run stops there, with
the reason, and keeps its last good records).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .learner_state import LearnerState

COLUMNS = (
    "samples",
    "iterations",
    "J",
    "grad_norm",
    "eta",
    "mean_reward",
    "critic_error",
    "tau_mix",
    "wall_time",
    "collapsed",
)
"""Recorded metrics, per run (plus `method` and `seed` in tables). `collapsed` is 1 from the record where the
run was flagged collapsed on (see `collapse_rule`), else 0."""
COLLAPSE_FLOOR, COLLAPSE_PEAK = 0.01, 0.1


def collapse_rule(ratio: float, peak: float, j: float, j0: float) -> bool:
    """Collapsed: exact J below 1% of J* after having passed 10% of J* (`peak`), or below 1% of J* and below a
    tenth of the starting policy's J `j0` when that was positive (the policy locked onto a loop that never
    reaches the goal). A start at J ≤ 0 (traps cost more than the uniform policy earns) is no collapse."""
    return ratio < COLLAPSE_FLOOR and (peak >= COLLAPSE_PEAK or (j0 > 0 and j < j0 / 10))


class Point(NamedTuple):
    """A run's state at a record point: what a record reads."""

    theta: np.ndarray
    omega: np.ndarray
    eta: float
    reward_sum: float
    samples: int
    t: int
    wall: float

    @classmethod
    def of(cls, state: LearnerState, wall: float) -> Point:
        return cls(state.theta, state.omega, float(state.eta), state.reward_sum, state.samples, state.t, wall)

    @classmethod
    def copy(cls, snaps, j: int, wall: float) -> Point:
        """Slot j of a run's `kernels.Snapshots`."""
        return cls(
            snaps.theta[j],
            snaps.omega[j],
            float(snaps.eta[j]),
            float(snaps.reward_sum[j]),
            int(snaps.samples[j]),
            int(snaps.t[j]),
            wall,
        )


def _finite(name: str, value: float) -> bool:
    return math.isfinite(value) or (
        name == "tau_mix" and not value < math.inf
    )  # τ_mix: inf = not mixed, NaN = not computed


@dataclass
class Records:
    """One run's recorded metrics, one list per column, with the collapse flag and the finiteness guard."""

    columns: dict[str, list] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    collapsed_at: int = 0
    """Samples at the record where the run was flagged collapsed (0: never)."""
    peak_ratio: float = 0.0
    """The highest exact J / J* recorded so far."""

    def __len__(self) -> int:
        return len(self.columns["samples"])

    def add(self, row: dict[str, float], j_star: float) -> str:
        """Append `row` (its `collapsed` column set here) and return ""; or, when a metric is not finite,
        append nothing and return why the run must stop."""
        row = dict(row, collapsed=0.0)
        J = row["J"]
        if j_star > 0 and self.columns["J"] and math.isfinite(J):
            ratio = J / j_star
            if not self.collapsed_at and collapse_rule(ratio, self.peak_ratio, J, self.columns["J"][0]):
                self.collapsed_at = int(row["samples"])
            self.peak_ratio = max(self.peak_ratio, ratio)
            row["collapsed"] = float(bool(self.collapsed_at))
        bad = [k for k, v in row.items() if not _finite(k, v)]
        if bad:
            return (
                f"the exact metrics diverged at sample {int(row['samples']):,}: {', '.join(bad)} of the policy reached "
                "there is not finite. The run stopped there with its last good records; smaller step sizes keep it bounded"
            )
        for k in COLUMNS:
            self.columns[k].append(row[k])
        return ""

    def to_dict(self) -> dict:
        return {
            "records": {k: list(v) for k, v in self.columns.items()},
            "collapsed_at": self.collapsed_at,
            "peak_ratio": self.peak_ratio,
        }

    @classmethod
    def from_dict(cls, saved: dict) -> Records:
        """From a save file's run (a column missing from an older file is filled with zeros)."""
        rec = saved["records"]
        n = len(rec["J"])
        columns = {k: list(rec.get(k, [0.0] * n)) for k in COLUMNS}
        return cls(columns, int(saved.get("collapsed_at", 0)), float(saved.get("peak_ratio", 0.0)))
