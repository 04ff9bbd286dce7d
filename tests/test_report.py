"""The HTML report: self-contained (no external script or link), with the verdict, the config, the final
numbers and a rerun command that reproduces the config; the CLI's train and reproduce write the same report."""

import html
import json
import re
import shlex

import numpy as np
import pytest

from mac_core import GridSpec
from mac_core.__main__ import main
from mac_core.experiments import verdict
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Results, train
from mac_core.model.mdp import TabularMDP
from mac_core.presentation import why
from mac_core.presentation.report import _stopped, final_rows, report_html, rerun_command, seed_markdown, seed_rows

CFG = TrainConfig(map="paper-6x6", t_max=8, lr_actor=0.01, seeds=(0, 1, 2), budget=4_000, record_points=20)


@pytest.fixture(scope="module")
def results():
    return train(CFG)


def _external_refs(text: str) -> list[str]:
    """src= or href= attributes of script, link, img and iframe tags that point off the file."""
    tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", text, flags=re.I)
    return [t for t in tags if re.search(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", t, flags=re.I)]


def test_the_report_is_self_contained_with_verdict_config_and_numbers(results):
    text = report_html(results, "a title")
    assert _external_refs(text) == []
    assert "<script" in text and len(text) > 1_000_000  # plotly.js inlined
    assert text.count('class="plotly-graph-div"') == 2
    v = verdict.verdict(results.table(), results.j_star, _stopped(results), results.j_min)
    assert f"Verdict at {v.samples:,} samples per run: {html.escape(v.sentence)}." in text
    for e in v.estimates.values():
        assert html.escape(e.text()) in text
    because = why.why(CFG, TabularMDP.from_grid(CFG.grid_spec()), v, results.table(), results.j_star)
    assert because and f"<b>Why.</b> {html.escape(because)}" in text  # the Train page's sentence, word for word
    assert html.escape(CFG.to_json()) in text
    assert html.escape(rerun_command(CFG)) in text
    rows = final_rows(results)
    assert [r["method"] for r in rows] == ["MAC", "Vanilla AC"] and all(r["seeds"] == "3" for r in rows)


def test_external_references_would_be_caught():
    assert _external_refs('<script src="https://cdn.plot.ly/plotly.min.js"></script>')
    assert _external_refs("<link rel=stylesheet href=//fonts.example.com/a.css>")
    assert not _external_refs('<a href="https://arxiv.org">paper</a><script>var u = "https://x";</script>')


@pytest.mark.parametrize(
    "cfg",
    [
        CFG,
        TrainConfig(map=GridSpec.from_text("S..\n.#.\n..G"), method="mac", seeds=(4,), budget=2_000, tau_points=5),
        TrainConfig(budget=1_000, record_points=20, optimizer="adagrad", rollout_start="restart"),
    ],
)
def test_the_rerun_command_reproduces_the_config(cfg, tmp_path):
    args = shlex.split(rerun_command(cfg))
    assert args[:4] == ["python", "-m", "mac_core", "train"]
    assert main([*args[3:], "--out", str(tmp_path)]) == 0
    back = TrainConfig.from_json((tmp_path / "train.config.json").read_text())
    assert back.replace(map=back.grid_spec()) == cfg.replace(map=cfg.grid_spec())
    text = (tmp_path / "train.html").read_text()  # the CLI writes the same report
    assert "Verdict at" in text and html.escape(rerun_command(cfg)) in text and _external_refs(text) == []


def test_reproduce_writes_the_report(tmp_path):
    assert main(["reproduce", "fig1a", "--budget", "2000", "--seeds", "0", "1", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "fig1a.html").read_text()
    assert "Verdict at" in text and "Paper Figure 1a" in text and _external_refs(text) == []
    assert json.loads((tmp_path / "fig1a.config.json").read_text())["t_max"] == 8


def test_the_report_shows_each_seeds_value_beside_the_verdict(results):
    text = report_html(results)
    v = verdict.verdict(results.table(), results.j_star, _stopped(results), results.j_min)
    rows = seed_rows(v)
    assert [r[f"J/J* at {v.samples:,} samples"] for r in rows] == ["MAC", "Vanilla AC"]
    for (method, seed), value in v.seeds.items():
        row = rows[0 if method == "mac" else 1]
        assert row[f"seed {seed}"] == f"{value:.3f}"
        assert f"<td>{value:.3f}</td>" in text
    assert text.index("Each seed") < text.index("Final numbers")  # with the verdict


def _near_optimum_results(stopped: bool = False) -> Results:
    """Three seeds per method, records at 0 and 1,000 samples; MAC ends at 0.98–1.0 J* (J* = 0.1, J_min = 0)."""
    finals = {"mac": [0.098, 0.1, 0.0995], "vanilla": [0.002, 0.0, 0.001]}
    rows = {c: [] for c in ("method", "seed", "samples", "J", "grad_norm", "critic_error", "tau_mix")}
    for m, values in finals.items():
        for seed, j in enumerate(values):
            for x, y in ((0, 0.0), (1000 if not (stopped and m == "vanilla" and seed == 2) else 400, j)):
                for c, v in zip(rows, (m, seed, x, y, 0.5 - y, 0.01 * (seed + 1) ** 3, 10.0 + 40 * seed), strict=True):
                    rows[c].append(v)
    table = {c: np.array(v, dtype=object if c == "method" else float) for c, v in rows.items()}
    stops = {f"{m}/{s}": "" for m in finals for s in range(3)}
    if stopped:
        stops["vanilla/2"] = "diverged"
    return Results(CFG, table, 0.1, stops, None, 0.0)


def test_no_printed_interval_leaves_what_is_possible():
    r = _near_optimum_results()
    mac, vanilla = final_rows(r)
    assert mac["final J/J*"].endswith("to 1)") and mac["final J(θ)"].endswith("to 0.1)")  # clipped at J*
    assert vanilla["final J/J*"].startswith("0.01 (0 to") and "(0 to" in vanilla["final J(θ)"]  # at J_min = 0
    assert "(0 to" in mac["final critic error"]  # a norm: never below 0
    v = verdict.verdict(r.table(), r.j_star, set(), r.j_min)
    assert v.estimates["mac"].high == 1.0 and v.estimates["vanilla"].low == 0.0


def test_the_seed_table_marks_a_stopped_run():
    r = _near_optimum_results(stopped=True)
    v = verdict.verdict(r.table(), r.j_star, _stopped(r), r.j_min)
    rows = seed_rows(v)
    assert rows[1]["seed 2"] == "stopped" and rows[1]["seed 0"] == "0.020"
    assert rows[0] == {"J/J* at 1,000 samples": "MAC", "seed 0": "0.980", "seed 1": "1.000", "seed 2": "0.995"}
    md = seed_markdown(v).splitlines()
    assert md[0] == "| J/J* at 1,000 samples | seed 0 | seed 1 | seed 2 |" and len(md) == 4
    assert md[3] == "| Vanilla AC | 0.020 | 0.000 | stopped |"


def test_the_report_says_yet_only_of_a_run_still_training(results):
    from mac_core.learning.trainer import Trainer
    from mac_core.presentation.report import _still_training

    assert not _still_training(results, results.table())
    assert "no clear difference yet" not in report_html(results)
    tr = Trainer(CFG)
    tr.advance(CFG.budget // 2)
    partial = tr.results()
    assert _still_training(partial, partial.table())
    v = verdict.verdict(partial.table(), partial.j_star, _stopped(partial), running=True)
    assert f"Verdict at {v.samples:,} samples per run: {html.escape(v.sentence)}." in report_html(partial)
