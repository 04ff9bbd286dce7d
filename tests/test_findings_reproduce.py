"""Every Findings headline, opened and trained: its config is the study's (settings, step sizes, seeds), and the
Train page's verdict and the run's numbers are the headline's.

The headlines were recomputed on this code (`python -m mac_core study --rerun-headlines`), so the numbers agree
to the table's rounding; the verdict of the Train page (read where every run has reached) lies within each
headline's interval. Cost: the runs behind the headlines, `study_report.headline_cost` (90 runs, 240M samples).
"""

import math
import os

import numpy as np
import pytest

from mac_core.experiments import study
from mac_core.experiments.stats import t_interval
from mac_core.experiments.verdict import SENTENCES, verdict
from mac_core.learning.trainer import Trainer
from mac_core.presentation import study_report

HEADLINES = study_report.headlines(study.read_findings())


def _trained(cfg):
    tr = Trainer(cfg)
    while not tr.done:
        tr.advance(cfg.budget, workers=os.cpu_count() or 1)
    return tr


def _median_to(res, method: str, ratio: float) -> float:
    hits = [x for (m, _), x in res.samples_to(ratio).items() if m == method]
    return float(np.median([math.inf if math.isnan(x) else x for x in hits]))


def _num(x: str) -> float:
    return math.inf if x in ("", "inf") else float(x)


@pytest.mark.slow
@pytest.mark.parametrize("row", HEADLINES, ids=[" · ".join(map(str, study_report.finding_key(h))) for h in HEADLINES])
def test_a_headline_opened_and_trained_gives_its_numbers(row):
    cfg = study.finding_config(row)
    # the study's seeds, and a count the Train page's Seeds box can hold (it runs seeds 0 .. n-1)
    assert cfg.seeds == study.study_seeds(row) == tuple(range(int(row["seeds"])))
    tr = _trained(cfg)
    res = tr.results()
    v = verdict(tr.table(), tr.j_star, running=not tr.done)
    assert v.sentence == row["verdict"], (v.sentence, row["verdict"])
    assert v.outcome == next(k for k, s in SENTENCES.items() if s == row["verdict"])
    for m in ("mac", "vanilla"):
        mean, half = float(row[f"{m}_final"]), float(row[f"{m}_final_ci"])
        # the run's final J/J* over seeds, as the study summarised it: the headline's numbers to its rounding
        i = t_interval(res.final(m) / res.j_star)
        assert (round(i.mean, 4), round(i.half, 4)) == (mean, half), m
        assert _median_to(res, m, 0.9) == _num(row[f"{m}_to_90"]), m
        if row["part"] != "A":
            assert _median_to(res, m, 0.5) == _num(row[f"{m}_to_50"]), m
        # the Train page's estimate lies within the headline's interval
        e = v.estimates[m]
        assert mean - half - 5e-4 <= e.mean <= mean + half + 5e-4, (m, e.mean, mean, half)


def _shrunk(row: dict, budget: int) -> dict:
    """A finding with a smaller budget (its config too): the same runs, cut short."""
    import json

    cfg = study.finding_config(row).replace(budget=budget)
    return {**row, "budget": str(budget), "config": json.dumps(cfg.to_dict(), separators=(",", ":"))}


def test_rerunning_a_finding_through_the_sweep_gives_what_its_open_button_trains(tmp_path):
    row = _shrunk(next(h for h in HEADLINES if h["part"] == "B"), 20_000)
    (new,) = study.rerun_findings([row], str(tmp_path), progress=False, workers=1)
    res = _trained(study.finding_config(new)).results()
    for m in ("mac", "vanilla"):
        i = t_interval(res.final(m) / res.j_star)
        assert (round(i.mean, 4), round(i.half, 4)) == (new[f"{m}_final"], new[f"{m}_final_ci"])
        assert _median_to(res, m, 0.5) == new[f"{m}_to_50"]
    assert study.finding_config(new) == study.finding_config(row)  # settings, step sizes and seeds kept


def test_rerun_headlines_cli_retrains_only_the_headlines_and_says_what_it_costs(tmp_path, capsys):
    from mac_core.__main__ import main

    # every row cut short, budgets in the same order (part A's headlines are at its smaller budget): seconds
    table = [_shrunk(f, int(f["budget"]) // 1000) for f in study.read_findings()]
    path = tmp_path / "findings.csv"
    study.write_findings(table, str(path))
    args = ["study", "--rerun-headlines", "--findings", str(path), "--out", str(tmp_path / "runs")]
    assert main([*args, "--report", str(tmp_path / "R.md"), "--no-png", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    runs, samples = study_report.headline_cost(table)
    assert f"findings: {len(HEADLINES)} headline(s) again: {runs:,} runs, {samples:,} samples" in out
    assert runs == sum(2 * int(h["seeds"]) for h in HEADLINES)
    # a recomputed row can hand its place among the headlines to another, which is then trained too
    rerun = {line.removesuffix(":") for line in out.splitlines() if " · " in line and line.endswith(":")}
    after = study.read_findings(str(path))
    first = study_report.headlines(table)
    assert len(after) == len(table) and {" · ".join(map(str, study_report.finding_key(h))) for h in first} <= rerun
    assert {" · ".join(map(str, study_report.finding_key(h))) for h in study_report.headlines(after)} <= rerun
    for old, new in zip(table, after, strict=True):
        if " · ".join(map(str, study_report.finding_key(old))) not in rerun:  # only its seeds and words change
            assert {k: v for k, v in new.items() if k not in ("config", "verdict")} == {
                k: v for k, v in old.items() if k not in ("config", "verdict")
            }
    assert (tmp_path / "R.md").is_file()


def test_the_readme_states_what_rerunning_the_headlines_costs():
    import pathlib

    runs, samples = study_report.headline_cost(study.read_findings())
    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    line = next(line for line in readme.splitlines() if "--rerun-headlines" in line)
    assert f"({study_report._short(samples)} samples)" in line, (line, samples)
