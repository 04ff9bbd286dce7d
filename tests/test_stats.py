"""The one statistics module: the 95% t interval (checked against SciPy) and the rule that calls a method ahead."""

import numpy as np
import pytest
from scipy import stats as sps

from mac_core.experiments.stats import Interval, ahead, band_edges, half_widths, t_interval, t_quantile


@pytest.mark.parametrize("df", range(1, 11))
def test_the_t_table_is_students(df):
    assert t_quantile(df) == pytest.approx(sps.t.ppf(0.975, df), abs=6e-4)


def test_the_interval_is_scipys_t_interval():
    rng = np.random.default_rng(7)
    for n in range(2, 11):
        x = rng.normal(0.4, 0.1, n)
        i = t_interval(x)
        lo, hi = sps.t.interval(0.95, n - 1, loc=x.mean(), scale=sps.sem(x))
        assert (i.low, i.high) == pytest.approx((lo, hi), rel=1e-3)
        assert i.n == n and i.has_interval


def test_one_seed_has_no_interval_and_none_is_empty():
    assert t_interval([0.3]) == Interval(0.3, 0.0, 1)
    assert not t_interval([0.3]).has_interval
    assert t_interval([]).n == 0


def test_band_half_widths_equal_the_interval_of_each_column():
    rng = np.random.default_rng(3)
    values = rng.normal(size=(5, 4))
    values[3:, 2:] = np.nan  # two seeds stopped early: fewer values in the last columns
    n = np.sum(~np.isnan(values), axis=0)
    sd = np.array([np.std(c[~np.isnan(c)], ddof=1) for c in values.T])
    for k, half in enumerate(half_widths(sd, n)):
        assert half == pytest.approx(t_interval(values[~np.isnan(values[:, k]), k]).half)
    assert half_widths(np.array([1.0]), np.array([1]))[0] == 0.0


def test_ahead_only_when_the_intervals_do_not_overlap():
    assert ahead(Interval(0.9, 0.05, 3), Interval(0.5, 0.05, 3)) == "a"
    assert ahead(Interval(0.5, 0.05, 3), Interval(0.9, 0.05, 3)) == "b"
    assert ahead(Interval(0.6, 0.06, 3), Interval(0.5, 0.05, 3)) == "none"  # 0.54 < 0.55: they overlap
    assert ahead(Interval(0.9, 0.0, 1), Interval(0.1, 0.0, 1)) == "none"  # one seed: no interval to judge by


def test_an_interval_near_one_is_clipped_at_one_in_closed_form():
    # J/J* of three seeds near the optimum: mean 0.99, s = 0.01, t₀.₉₇₅,₂ · s/√3 = 0.0248, so the t interval
    # would reach 1.0148 — above J*, which no policy beats; clipped to [J_min/J*, 1] it ends at 1
    values = [0.98, 0.99, 1.0]
    half = 4.303 * 0.01 / np.sqrt(3)
    i = t_interval(values, bounds=(0.0, 1.0))
    assert i.mean == pytest.approx(0.99) and i.half == pytest.approx(half, rel=1e-3)
    assert i.high == 1.0 and i.low == pytest.approx(0.99 - half, rel=1e-6) and i.clipped
    assert t_interval(values).high == pytest.approx(0.99 + half, rel=1e-6)  # unbounded: the plain t interval
    # near the floor (J_min = 0 here): the low edge stops at 0
    j = t_interval([0.0, 0.0, 0.03], bounds=(0.0, 1.0))
    assert j.low == 0.0 and j.high == pytest.approx(0.01 + 4.303 * 0.03 / np.sqrt(3) / np.sqrt(3), rel=1e-3)
    # inside the range nothing changes, and a mean past a bound by rounding is kept inside
    assert t_interval([0.4, 0.5, 0.6], (0.0, 1.0)) == Interval(0.5, t_interval([0.4, 0.5, 0.6]).half, 3, 0.0, 1.0)
    assert not t_interval([0.4, 0.5, 0.6], (0.0, 1.0)).clipped
    assert t_interval([1 + 1e-12, 1 + 1e-12], (0.0, 1.0)).mean == 1.0


def test_band_edges_clip_as_the_interval_does():
    lo, hi = band_edges(np.array([0.99, 0.5, 0.01]), np.array([0.03, 0.1, 0.05]), 0.0, 1.0)
    assert list(hi) == pytest.approx([1.0, 0.6, 0.06]) and list(lo) == pytest.approx([0.96, 0.4, 0.0])


def test_clipping_never_changes_which_method_is_ahead():
    rng = np.random.default_rng(11)
    seen, cut = set(), 0
    for _ in range(2000):
        floor, ceiling = sorted(rng.uniform(-0.5, 1.5, 2))
        a, b = (rng.uniform(floor, ceiling, int(rng.integers(1, 6))) for _ in range(2))
        plain, clipped = (
            ahead(t_interval(a), t_interval(b)),
            ahead(t_interval(a, (floor, ceiling)), t_interval(b, (floor, ceiling))),
        )
        assert plain == clipped
        seen.add(plain)
        cut += t_interval(a, (floor, ceiling)).clipped
    assert seen == {"a", "b", "none"} and cut > 500  # every outcome, and many intervals cut by the range


def test_a_gap_of_rounding_alone_calls_no_method_ahead():
    """Slip 1: every policy earns the same J, so both methods' seeds agree to the last bits."""
    from mac_core.experiments.stats import Interval, ahead

    a, b = Interval(0.5, 0.0, 3), Interval(0.5 + 2e-16, 0.0, 3)
    assert a.has_interval and ahead(a, b) == ahead(b, a) == "none"
    assert ahead(Interval(0.5, 0.0, 3), Interval(0.5 + 1e-6, 0.0, 3)) == "b"  # a real gap still counts
