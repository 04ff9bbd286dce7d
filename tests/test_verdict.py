"""The verdict: hand-made tables in which each outcome must occur; the interval is the closed-form t interval."""

import math

import numpy as np
import pytest
from scipy import stats

from mac_core.experiments.verdict import RULE, estimate, verdict


def _table(finals: dict[str, list[float]], budget: int = 1000, last: dict | None = None) -> dict:
    """Two records per run: J = 0 at 0 samples and J = finals[m][seed] at `budget` (or last[(m, seed)])."""
    rows = {"method": [], "seed": [], "samples": [], "J": []}
    for m, values in finals.items():
        for seed, v in enumerate(values):
            end = (last or {}).get((m, seed), budget)
            for x, j in ((0, 0.0), (end, v)):
                rows["method"].append(m)
                rows["seed"].append(seed)
                rows["samples"].append(x)
                rows["J"].append(j)
    return {
        "method": np.array(rows["method"], dtype=object),
        "seed": np.array(rows["seed"]),
        "samples": np.array(rows["samples"]),
        "J": np.array(rows["J"], dtype=float),
    }


def test_the_interval_is_the_t_interval_in_closed_form():
    values = [0.41, 0.55, 0.47, 0.60, 0.52]
    e = estimate(values, "mac")
    mean = sum(values) / 5
    s = math.sqrt(sum((v - mean) ** 2 for v in values) / 4)
    half = stats.t.ppf(0.975, 4) * s / math.sqrt(5)
    assert e.mean == pytest.approx(mean, rel=1e-12)
    assert e.low == pytest.approx(mean - half, rel=1e-3) and e.high == pytest.approx(mean + half, rel=1e-3)


@pytest.mark.parametrize(
    ("finals", "outcome", "sentence"),
    [
        ({"mac": [0.8, 0.82, 0.79], "vanilla": [0.3, 0.31, 0.29]}, "mac", "MAC ahead"),
        ({"mac": [0.3, 0.31, 0.29], "vanilla": [0.8, 0.82, 0.79]}, "vanilla", "vanilla ahead"),
        ({"mac": [0.3, 0.9, 0.5], "vanilla": [0.4, 0.8, 0.6]}, "none", "no clear difference"),
    ],
)
def test_each_outcome_occurs(finals, outcome, sentence):
    v = verdict(_table(finals), j_star=1.0)
    assert v.outcome == outcome and v.sentence == sentence
    assert v.samples == 1000


def test_ratios_are_of_j_star_and_overlapping_intervals_are_no_difference():
    # means 0.5 and 0.6 of J* = 2, with intervals that overlap by a little
    v = verdict(_table({"mac": [1.0, 1.1, 0.9], "vanilla": [1.2, 1.3, 1.1]}), j_star=2.0)
    assert v.estimates["mac"].mean == pytest.approx(0.5) and v.estimates["vanilla"].mean == pytest.approx(0.6)
    assert v.estimates["mac"].high > v.estimates["vanilla"].low
    assert v.outcome == "none"


def test_one_seed_says_so():
    v = verdict(_table({"mac": [0.9], "vanilla": [0.1]}), j_star=1.0)
    assert v.outcome == "none" and "one seed" in v.sentence
    assert "one seed" in v.estimates["mac"].text()


def test_one_method_has_nothing_to_compare():
    v = verdict(_table({"vanilla": [0.2, 0.3]}), j_star=1.0)
    assert v.outcome == "single" and "nothing to compare" in v.sentence


def test_compared_at_the_samples_every_run_has_reached():
    # vanilla seed 1 has only reached 500 samples: every run is read at 500 (half way up its line)
    t = _table({"mac": [0.8, 0.8], "vanilla": [0.4, 0.4]}, last={("vanilla", 1): 500})
    v = verdict(t, j_star=1.0)
    assert v.samples == 500
    assert v.estimates["mac"].mean == pytest.approx(0.4)
    assert v.estimates["vanilla"].mean == pytest.approx(0.3)  # seed 0 read half way up: 0.2; seed 1: 0.4
    # a run that stopped early (diverged) does not hold the others back; it drops out past its last record
    v = verdict(t, j_star=1.0, stopped={("vanilla", 1)})
    assert v.samples == 1000 and v.estimates["vanilla"].n_seeds == 1


def test_empty_table_has_no_verdict_and_the_rule_is_stated():
    assert verdict(_table({}), j_star=1.0) is None
    assert "95%" in RULE and "ahead" in RULE and "no clear difference" in RULE and "yet" in RULE


def test_yet_only_while_the_runs_are_still_training():
    overlap = _table({"mac": [0.3, 0.9, 0.5], "vanilla": [0.4, 0.8, 0.6]})
    assert verdict(overlap, j_star=1.0, running=True).sentence == "no clear difference yet"
    assert verdict(overlap, j_star=1.0, running=False).sentence == "no clear difference"
    assert verdict(overlap, j_star=1.0).sentence == "no clear difference"  # a finished table by default
    one_seed = verdict(_table({"mac": [0.9], "vanilla": [0.1]}), j_star=1.0, running=True)
    assert one_seed.sentence.startswith("no clear difference yet (one seed")
    ahead = _table({"mac": [0.8, 0.82, 0.79], "vanilla": [0.3, 0.31, 0.29]})
    assert verdict(ahead, j_star=1.0, running=True).sentence == "MAC ahead"  # "yet" belongs to no difference only


def test_a_grid_without_a_positive_optimum_compares_j_itself():
    # rewards all ≤ 0 (the builder allows it) give J* ≤ 0: J/J* is meaningless, and J* = 0 must not crash
    t = _table({"mac": [-0.1, -0.11, -0.09], "vanilla": [-0.5, -0.51, -0.49]})
    for j_star in (0.0, -0.05):
        v = verdict(t, j_star=j_star)
        assert v.unit == "J" and v.outcome == "mac"
        assert v.estimates["mac"].mean == pytest.approx(-0.1)
    assert verdict(t, j_star=1.0).unit == "J/J*"


def _numbers(text: str) -> list[float]:
    import re

    return [float(x) for x in re.findall(r"-?\d+\.\d+", text)]


def test_intervals_near_j_star_are_clipped_at_one_and_the_printed_numbers_stay_in_range():
    # three seeds at 0.982 … 1.0 of J*: the t interval would reach above 1 (J* is the best any policy earns)
    finals = {"mac": [0.982, 1.0, 0.995], "vanilla": [0.02, 0.0, 0.01]}
    v = verdict(_table(finals), j_star=1.0, j_min=0.0)
    mac, van = v.estimates["mac"], v.estimates["vanilla"]
    plain = estimate(finals["mac"], "mac")
    assert plain.high > 1 and mac.high == 1.0 and mac.low == pytest.approx(plain.low)
    assert van.low == 0.0 and van.high == pytest.approx(estimate(finals["vanilla"], "vanilla").high)
    for e in (mac, van):
        assert all(0.0 <= x <= 1.0 for x in _numbers(e.text())), e.text()
    # J* = 2, J_min = 0.5: J/J* lies in [0.25, 1], and the intervals stop there
    v2 = verdict(_table({"mac": [2.0, 1.9, 2.0], "vanilla": [0.5, 0.55, 0.5]}), j_star=2.0, j_min=0.5)
    assert v2.estimates["mac"].high == 1.0 and v2.estimates["vanilla"].low == 0.25
    # the rule is the same on clipped intervals: the outcome is the unclipped one
    assert v.outcome == verdict(_table(finals), j_star=1.0).outcome == "mac"
    assert "clipped" in RULE and "least average reward" in RULE


def test_an_overlap_found_by_the_clipped_intervals_is_the_unclipped_one():
    # both near J*: their t intervals overlap above 1; clipped at 1 they still overlap
    t = _table({"mac": [0.99, 1.0, 0.97], "vanilla": [0.96, 1.0, 0.99]})
    assert verdict(t, 1.0, j_min=0.0).outcome == verdict(t, 1.0).outcome == "none"
    e = verdict(t, 1.0, j_min=0.0).estimates["mac"]
    assert e.interval.low == e.low and e.interval.high == e.high == 1.0  # the asymmetric interval, kept


def test_each_seeds_value_is_kept_beside_the_verdict():
    t = _table({"mac": [0.8, 0.6], "vanilla": [0.4, 0.2]}, last={("vanilla", 1): 500})
    v = verdict(t, j_star=2.0, stopped={("vanilla", 1)})
    assert v.seeds[("mac", 0)] == pytest.approx(0.4) and v.seeds[("mac", 1)] == pytest.approx(0.3)
    assert v.seeds[("vanilla", 0)] == pytest.approx(0.2) and math.isnan(v.seeds[("vanilla", 1)])  # stopped
    assert v.estimates["mac"].mean == pytest.approx((0.4 + 0.3) / 2)
