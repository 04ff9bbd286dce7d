"""The HTML report: self-contained (no external script or link), with the verdict, the config, the final
numbers and a rerun command that reproduces the config; the CLI's train and reproduce write the same report."""

import html
import json
import re
import shlex

import pytest

from mac_core import GridSpec
from mac_core.__main__ import main
from mac_core.experiments import verdict
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import train
from mac_core.model.mdp import TabularMDP
from mac_core.presentation import why
from mac_core.presentation.report import _stopped, final_rows, report_html, rerun_command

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
    v = verdict.verdict(results.table(), results.j_star, _stopped(results))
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
