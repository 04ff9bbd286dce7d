"""The one statistics module: the 95% t interval (checked against SciPy) and the rule that calls a method ahead."""

import numpy as np
import pytest
from scipy import stats as sps

from mac_core.experiments.stats import Interval, ahead, half_widths, t_interval, t_quantile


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
