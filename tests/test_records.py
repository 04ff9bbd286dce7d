"""A run's records and their guard: the collapse flag, no record that is not finite, save and load."""

import math

from mac_core.learning.records import COLUMNS, Records


def row(samples, J, **extra):
    base = {c: 0.0 for c in COLUMNS if c != "collapsed"}
    return {**base, "samples": samples, "J": J, **extra}


def test_collapse_is_flagged_from_the_record_where_the_rule_first_holds():
    rec = Records()
    j_star = 0.1
    for samples, J in ((0, 0.004), (10, 0.02), (20, 0.0005), (30, 0.05)):
        assert rec.add(row(samples, J), j_star) == ""
    assert rec.collapsed_at == 20  # below 1% of J* after passing 10%
    assert rec.columns["collapsed"] == [0.0, 0.0, 1.0, 1.0]  # and stays flagged
    assert math.isclose(rec.peak_ratio, 0.5)


def test_a_record_that_is_not_finite_is_refused_with_its_reason():
    rec = Records()
    assert rec.add(row(0, 0.01), 0.1) == ""
    reason = rec.add(row(5_000, 0.02, critic_error=math.nan), 0.1)
    assert "sample 5,000" in reason and "critic_error" in reason
    assert len(rec) == 1  # nothing appended
    assert rec.add(row(6_000, 0.02, tau_mix=math.inf), 0.1) == ""  # not mixed is a value, not a failure
    assert rec.add(row(7_000, 0.02, tau_mix=math.nan), 0.1) == ""  # not computed
    assert rec.add(row(8_000, 0.02, tau_mix=-math.inf), 0.1) != ""


def test_saved_records_load_and_a_missing_column_reads_as_zeros():
    rec = Records()
    rec.add(row(0, 0.01), 0.1)
    rec.add(row(10, 0.0001), 0.1)
    back = Records.from_dict(rec.to_dict())
    assert back == rec
    old = rec.to_dict()
    del old["records"]["collapsed"], old["collapsed_at"], old["peak_ratio"]
    back = Records.from_dict(old)
    assert back.columns["collapsed"] == [0.0, 0.0] and back.collapsed_at == 0
