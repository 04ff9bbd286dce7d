"""Statistics over seeds: the 95% Student-t interval and the rule that calls one method ahead.

Every page, the HTML report, the CLI and the study judge with these two: `t_interval` (mean ± t₀.₉₇₅,ₙ₋₁ · s/√n
over n seeds) and `ahead` (one method is ahead when its whole interval lies above the other's; with one seed
there is no interval, so nothing is ahead).

A quantity that cannot leave a range (J/J* lies in [J_min/J*, 1], J_min the least average reward any policy
earns) gets the t interval clipped to that range (`bounds`), so no interval or band claims an impossible
value; chart bands are clipped the same way (`band_edges`). Clipping never changes what `ahead` says: each
mean lies in the range, so two intervals that overlap still overlap once clipped, and two that do not overlap
do not start to (see `ahead`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}
"""0.975 quantiles of Student's t for 1..10 degrees of freedom (a sweep has at most 10 seeds; see `t_quantile`)."""


def t_quantile(df: int) -> float:
    """0.975 quantile of Student's t with `df` degrees of freedom (1.96, the normal's, beyond the table)."""
    return _T975.get(df, 1.96)


@dataclass(frozen=True)
class Interval:
    """The mean of n values and the half-width of its 95% t interval (0 for one value: no interval), clipped
    to [floor, ceiling], the values the quantity can take (unbounded unless given)."""

    mean: float
    half: float
    n: int
    floor: float = -math.inf
    ceiling: float = math.inf

    @property
    def low(self) -> float:
        return max(self.mean - self.half, self.floor)

    @property
    def high(self) -> float:
        return min(self.mean + self.half, self.ceiling)

    @property
    def clipped(self) -> bool:
        """Does the range cut the t interval (on either side)?"""
        return self.mean - self.half < self.floor or self.mean + self.half > self.ceiling

    @property
    def has_interval(self) -> bool:
        return self.n > 1


def t_interval(values, bounds: tuple[float, float] | None = None) -> Interval:
    """Mean and 95% Student-t interval (n − 1 degrees of freedom) of `values`, one per seed; with `bounds`
    (floor, ceiling), the values can take no other, the interval is clipped to them (and the mean, which can
    leave them only by rounding, is kept inside)."""
    v = np.asarray(values, dtype=float).ravel()
    n = len(v)
    floor, ceiling = bounds if bounds is not None else (-math.inf, math.inf)
    if n == 0:
        return Interval(math.nan, math.nan, 0, floor, ceiling)
    mean = float(v.mean())
    if bounds is not None:
        mean = min(max(mean, floor), ceiling)
    if n < 2:
        return Interval(mean, 0.0, n, floor, ceiling)
    return Interval(mean, t_quantile(n - 1) * float(v.std(ddof=1)) / math.sqrt(n), n, floor, ceiling)


def half_widths(sd: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The 95% t half-widths for arrays of standard deviations and counts (0 where n < 2): a band's edges."""
    n = np.asarray(n)
    q = np.array([t_quantile(int(k) - 1) if k > 1 else 0.0 for k in n.ravel()]).reshape(n.shape)
    return q * np.asarray(sd) / np.sqrt(np.maximum(n, 1))


def band_edges(mean, half, floor: float = -math.inf, ceiling: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """A band's (lower, upper) edges: mean ∓ half clipped to [floor, ceiling], as `Interval` clips."""
    mean, half = np.asarray(mean, dtype=float), np.asarray(half, dtype=float)
    return np.maximum(mean - half, floor), np.minimum(mean + half, ceiling)


TIE = 1e-9
"""Intervals closer than this (relative to the means) are not apart: floating-point rounding, not a difference."""


def ahead(a: Interval, b: Interval) -> str:
    """ "a" or "b" when that one's whole interval lies above the other's, else "none" (overlap, or one seed).

    On clipped intervals the answer is the one on unclipped ones: with both means in [floor, ceiling], a.low ≤
    b.high implies max(a.low, floor) ≤ min(b.high, ceiling) (a.low ≤ a.mean ≤ ceiling, floor ≤ b.mean ≤
    b.high), and clipping only raises a low edge or lowers a high one."""
    if not (a.has_interval and b.has_interval):
        return "none"
    # a gap of rounding alone is no gap: on a grid where every policy earns the same J, two methods' seeds
    # agree to the last bits, their intervals have no width, and their means differ by ~1e-16
    tie = TIE * max(1.0, abs(a.mean), abs(b.mean))
    if a.low > b.high + tie:
        return "a"
    if b.low > a.high + tie:
        return "b"
    return "none"
