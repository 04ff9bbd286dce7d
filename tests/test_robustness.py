"""The robustness table: slowdowns of one fixed setting against each grid's best, on rows with known answers."""

import math

import pytest

from mac_core.experiments import robustness as R

BUDGET = 1000


def _row(grid, method, setting, lr, seed, samples, final=1.0, phase="report", formulation="continue"):
    return {
        "map": grid,
        "method": method,
        "t_max": setting if method == "mac" else "",
        "vanilla_rollout": setting if method == "vanilla" else "",
        "lr_actor": lr,
        "seed": seed,
        "phase": phase,
        "rollout_start": "restart" if formulation == "restart" else "continue",
        "episode_length": 200 if formulation == "episodes" else 0,
        "samples_to_90": "" if samples is None else samples,
        "final_j_ratio": final,
        "budget": BUDGET,
    }


def _rows(samples: dict, seeds=(0, 1, 2), phase="report", finals=None):
    """samples: {(grid, method, setting): samples to 0.9 J* (one number for every seed, or a list)}."""
    out = []
    for (grid, method, setting), x in samples.items():
        for i, seed in enumerate(seeds):
            s = x[i] if isinstance(x, list) else x
            f = (finals or {}).get((grid, method, setting), 1.0)
            out.append(_row(grid, method, setting, 0.1, seed, s, final=f, phase=phase))
    return out


def _by(table, method, setting):
    return next(r for r in table if r["method"] == method and r["setting"] == setting)


def test_slowdowns_against_each_grids_best():
    # MAC T_max 16 is best on g1, T_max 64 on g2; vanilla N 4 is 3x slower than MAC's best everywhere
    rows = _rows(
        {
            ("g1", "mac", 16): 100,
            ("g1", "mac", 64): 200,
            ("g2", "mac", 16): 400,
            ("g2", "mac", 64): 100,
            ("g1", "vanilla", 4): 300,
            ("g2", "vanilla", 4): 300,
        }
    )
    t = R.table(rows)
    a, b, v = _by(t, "mac", "T_max 16"), _by(t, "mac", "T_max 64"), _by(t, "vanilla", "N 4")
    assert (a["worst_slowdown"], a["worst_grid"]) == (pytest.approx(4.0), "g2")
    assert a["geomean_slowdown"] == pytest.approx(2.0)  # sqrt(1 * 4)
    assert (b["worst_slowdown"], b["worst_grid"]) == (pytest.approx(2.0), "g1")
    assert b["geomean_slowdown"] == pytest.approx(math.sqrt(2))
    # vanilla is its own best: no slowdown against itself, 3x against the best of either method
    assert v["worst_slowdown"] == pytest.approx(1.0)
    assert (v["worst_vs_any"], v["geomean_vs_any"]) == (pytest.approx(3.0), pytest.approx(3.0))
    # equal seeds: an interval of zero width around the point
    assert a["geomean_low"] == pytest.approx(2.0) and a["geomean_high"] == pytest.approx(2.0)
    assert (a["reached"], a["bounds"], a["seeds"], a["grids"]) == (2, 0, 3, 2)


def test_a_seed_that_never_gets_there_counts_at_the_budget_as_a_bound():
    rows = _rows({("g1", "mac", 16): 100, ("g1", "mac", 64): [100, 100, None]})
    b = _by(R.table(rows), "mac", "T_max 64")
    assert b["bounds"] == 1
    assert b["worst_slowdown"] == pytest.approx((BUDGET / 100) ** (1 / 3))  # geometric mean of 1, 1, 10


def test_where_no_setting_gets_there_final_j_decides():
    rows = _rows(
        {("g1", "mac", 16): None, ("g1", "mac", 64): None},
        finals={("g1", "mac", 16): 0.8, ("g1", "mac", 64): 0.4},
    )
    t = R.table(rows)
    assert _by(t, "mac", "T_max 16")["worst_slowdown"] == pytest.approx(1.0)
    assert _by(t, "mac", "T_max 64")["worst_slowdown"] == pytest.approx(2.0)
    assert _by(t, "mac", "T_max 64")["reached"] == 0


def test_the_interval_over_seeds_is_the_t_interval_of_the_log_geometric_means():
    # one grid; the setting's three seeds are 1x, 2x and 4x the best's typical samples
    rows = _rows({("g1", "mac", 16): [100, 100, 100], ("g1", "mac", 64): [100, 200, 400]})
    b = _by(R.table(rows), "mac", "T_max 64")
    logs = [0.0, math.log(2), math.log(4)]
    mean = sum(logs) / 3
    sd = math.sqrt(sum((x - mean) ** 2 for x in logs) / 2)
    half = 4.303 * sd / math.sqrt(3)
    assert b["geomean_slowdown"] == pytest.approx(2.0)
    assert (b["geomean_low"], b["geomean_high"]) == (
        pytest.approx(math.exp(mean - half)),
        pytest.approx(math.exp(mean + half)),
    )


def test_the_setting_is_chosen_on_the_tuning_seeds_and_judged_on_the_report_seeds():
    samples = {
        ("g1", "mac", 16): 100,
        ("g2", "mac", 16): 800,
        ("g1", "mac", 64): 200,
        ("g2", "mac", 64): 200,
        ("g1", "vanilla", 4): 100,
        ("g2", "vanilla", 4): 1000,
        ("g1", "vanilla", 16): 400,
        ("g2", "vanilla", 16): 900,
    }
    # the tuning seed says the opposite of the report seeds for MAC: the choice must follow the tuning seed
    tuning = {**samples, ("g2", "mac", 16): 150, ("g2", "mac", 64): 900}
    rows = _rows(tuning, seeds=(1000,), phase="tune") + _rows(samples, seeds=(0, 1))
    robust = R.summarise(rows)
    chosen = {r["method"]: r["setting"] for r in robust if r["chosen"] == "yes"}
    assert chosen == {"mac": "T_max 16", "vanilla": "N 4"}  # N 4: worst 1000/900; N 16: 400/100
    assert sum(r["chosen"] == "yes" for r in robust) == 2


def test_the_safer_method_needs_intervals_apart():
    base = {("g1", "mac", 16): [100, 110, 120], ("g1", "vanilla", 4): [400, 420, 440]}
    rows = _rows(base, seeds=(1000, 1001, 1002), phase="tune") + _rows(base)
    robust = [{k: str(v) for k, v in r.items()} for r in R.summarise(rows)]  # as read back from the CSV
    assert R.safer(robust, "continue")["outcome"] == "mac"
    close = {("g1", "mac", 16): [100, 300, 500], ("g1", "vanilla", 4): [150, 200, 600]}
    rows = _rows(close, seeds=(1000, 1001, 1002), phase="tune") + _rows(close)
    robust = [{k: str(v) for k, v in r.items()} for r in R.summarise(rows)]
    assert R.safer(robust, "continue")["outcome"] == "none"


def test_the_table_round_trips_through_its_csv(tmp_path):
    rows = _rows({("g1", "mac", 16): 100, ("g1", "vanilla", 4): 200}, seeds=(1000,), phase="tune")
    rows += _rows({("g1", "mac", 16): 100, ("g1", "vanilla", 4): 200})
    robust = R.summarise(rows)
    path = tmp_path / "robustness.csv"
    R.write_table(robust, str(path))
    back = R.read_table(str(path))
    assert [r["setting"] for r in back] == [r["setting"] for r in robust]
    assert set(back[0]) == set(R.ROBUSTNESS_COLUMNS)
    assert float(back[0]["geomean_vs_any"]) == pytest.approx(robust[0]["geomean_vs_any"], rel=1e-3)


def test_the_choice_guards_the_worst_grid_before_the_average():
    # T_max 16: best on three grids, 5x slower on the fourth (geometric mean 1.5); T_max 64: 2x everywhere
    samples = {("g1", "mac", 1): 50, ("g2", "mac", 1): 50, ("g3", "mac", 1): 50, ("g4", "mac", 1): 50}
    samples |= {(g, "mac", 16): 100 for g in ("g1", "g2", "g3")} | {("g4", "mac", 16): 500}
    samples |= {(g, "mac", 64): 200 for g in ("g1", "g2", "g3")} | {("g4", "mac", 64): 200}
    robust = R.summarise(_rows(samples, seeds=(1000,), phase="tune") + _rows(samples))
    assert {r["setting"] for r in robust if r["chosen"] == "yes"} == {"T_max 1"}
    del_best = {k: v for k, v in samples.items() if k[2] != 1}
    robust = R.summarise(_rows(del_best, seeds=(1000,), phase="tune") + _rows(del_best))
    a, b = _by(robust, "mac", "T_max 16"), _by(robust, "mac", "T_max 64")
    assert a["geomean_slowdown"] < b["geomean_slowdown"] and a["worst_slowdown"] > b["worst_slowdown"]
    assert b["chosen"] == "yes" and a["chosen"] == ""


def test_the_findings_page_shows_the_robustness_verdicts_and_each_regime_map(app_path):
    from streamlit.testing.v1 import AppTest

    from mac_core.experiments import study
    from mac_core.presentation import robustness_report

    robust = R.read_table(study.ROBUSTNESS_CSV)
    assert robust, "mac_core/data/robustness.csv is missing: run python -m mac_core study"
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert not at.exception, at.exception
    shown = " ".join(m.value for m in at.markdown)
    for form in robustness_report.FORMULATIONS:
        assert robustness_report.verdict_sentence(robust, form) in shown
    radio = at.radio(key="findings_regime_part")
    assert radio.options == [
        "part B: paper and slow grids, 1M samples",
        "part B′: restart, 3M samples",
        "part C: paper grids and grids with a near goal, 3M samples",
    ]
    radio.set_value("C").run()
    assert not at.exception, at.exception


def test_the_study_says_which_method_is_safer_in_each_formulation():
    """The committed table's answers, as the Findings page and lesson 3 state them."""
    from mac_core.experiments import study

    robust = R.read_table(study.ROBUSTNESS_CSV)
    outcome = {f: R.safer(robust, f)["outcome"] for f in ("continue", "episodes", "restart")}
    assert outcome == {"continue": "vanilla", "episodes": "vanilla", "restart": "mac"}
    assert len({r["worst_grid"] for r in robust}) > 1 and all(int(r["grids"]) == len(study.GRIDS_C) for r in robust)
