"""The study's summary and the Findings page: verdicts, best settings, ratios and one-click configs."""

import math

import pytest
from streamlit.testing.v1 import AppTest

from mac_core.experiments import study
from mac_core.experiments.sweep import COLUMNS
from mac_core.presentation import study_report


def _row(**kw):
    row = {k: "" for k in COLUMNS}
    row.update(
        map="paper-6x6", tau_mix_uniform="23.0", j_star="0.1", protocol="paper", phase="report",
        rollout_start="continue", episode_length="0", optimizer="sgd", schedule="constant", budget="1000000",
        lr_actor="0.01", auc_j_ratio="0.5", samples_to_50="", samples_to_90="", collapsed_at="",
    )  # fmt: skip
    row.update({k: str(v) for k, v in kw.items()})
    row["lr_critic"] = row["lr_reward"] = row["lr_actor"]
    row["seed"] = row["seed"] or "0"
    if row["method"] == "mac":
        row.setdefault("t_max", "8")
        row["t_max"] = row["t_max"] or "8"
        row["mlmc_variant"] = row["mlmc_variant"] or "paper"
    else:
        row["vanilla_rollout"] = row["vanilla_rollout"] or "3"
    return row


def test_part_a_verdicts_follow_the_intervals():
    rows = [_row(method="mac", seed=s, final_j_ratio=0.9 + 0.01 * s) for s in range(3)]
    rows += [_row(method="vanilla", seed=s, final_j_ratio=0.5 + 0.01 * s) for s in range(3)]
    rows += [_row(method="mac", seed=s, final_j_ratio=0.5 + 0.1 * s, rollout_start="restart") for s in range(3)]
    rows += [_row(method="vanilla", seed=s, final_j_ratio=0.6, rollout_start="restart") for s in range(3)]
    findings = study.summarise(rows, [])
    assert "| paper | continue | 0.910 ± 0.025 | 0.510 ± 0.025 | MAC ahead |" in study_report.markdown_tables(findings)
    (cont, rest) = sorted(findings, key=lambda f: f["formulation"])
    assert (cont["formulation"], cont["verdict"]) == ("continue", "MAC ahead")
    assert cont["mac_final"] == pytest.approx(0.91)
    # 95% t-interval of (0.5, 0.6, 0.7): 4.303 × 0.1 / √3
    assert rest["mac_final_ci"] == pytest.approx(4.303 * 0.1 / math.sqrt(3), abs=1e-3)
    assert rest["verdict"] == "level"
    cfg = study.finding_config({"config": cont["config"]})
    assert (cfg.method, cfg.t_max, cfg.vanilla_rollout, cfg.rollout_start) == ("both", 8, 3, "continue")


def test_part_b_picks_each_methods_best_setting_on_the_tuning_runs_and_bounds_the_ratio():
    tune = [
        _row(method="mac", phase="tune", protocol="fair", t_max=16, lr_actor=0.1, auc_j_ratio=0.2),
        _row(method="mac", phase="tune", protocol="fair", t_max=256, lr_actor=0.1, auc_j_ratio=0.7),
        _row(method="vanilla", phase="tune", protocol="fair", vanilla_rollout=4, lr_actor=0.5, auc_j_ratio=0.1),
        _row(method="vanilla", phase="tune", protocol="fair", vanilla_rollout=64, lr_actor=0.02, auc_j_ratio=0.3),
    ]
    report = [
        _row(method="mac", protocol="fair", t_max=256, lr_actor=0.1, seed=s, final_j_ratio=0.95, samples_to_90=x)
        for s, x in enumerate((400_000, 500_000, 600_000))
    ]
    report += [_row(method="mac", protocol="fair", t_max=16, lr_actor=0.1, seed=0, final_j_ratio=0.1)]
    report += [
        _row(method="vanilla", protocol="fair", vanilla_rollout=64, lr_actor=0.02, seed=s, final_j_ratio=0.3)
        for s in range(3)
    ]
    (f,) = study.summarise([], tune + report)
    assert (f["mac_setting"], f["vanilla_setting"], f["mac_lr"], f["vanilla_lr"]) == ("T_max 256", "N 64", 0.1, 0.02)
    assert f["mac_to_90"] == 500_000 and math.isinf(f["vanilla_to_90"])
    # vanilla never reached 0.9 J* within 1M samples: the ratio is a lower bound, budget / MAC's median
    assert (f["ratio_bound"], f["ratio_level"], f["ratio"]) == (">", "90", pytest.approx(2.0))
    cfg = study.finding_config(f)
    assert (cfg.t_max, cfg.vanilla_rollout, cfg.lr_actor, cfg.lr_vanilla) == (256, 64, 0.1, 0.02)


def test_the_repository_findings_table_reads_and_draws():
    findings = study.read_findings()
    assert findings, "mac_core/data/findings.csv is missing: run python -m mac_core study"
    assert {f["part"] for f in findings} == {"A", "B"}
    for f in findings:
        study.finding_config(f)  # every row opens
        assert study_report.sentence(f)
    figs = study_report.figures(findings)
    assert figs["regime-map"].layout.xaxis.title.text and figs["regime-map"].layout.yaxis.title.text
    assert len(study_report.headlines(findings)) >= 6


def test_findings_page_opens_a_headline_in_train(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert not at.exception
    first = study_report.headlines(study.read_findings())[0]
    at.button(key="findings_open_0").click().run()
    assert not at.exception
    cfg = study.finding_config(first)
    ss = at.session_state
    assert (ss["t_max"], ss["vanilla_rollout"], ss["rollout_start"], ss["method"]) == (
        cfg.t_max,
        cfg.vanilla_rollout,
        cfg.rollout_start,
        "both",
    )


def test_findings_page_without_a_table_says_how_to_make_it(app_path, monkeypatch, tmp_path):
    monkeypatch.setattr(study, "FINDINGS_CSV", str(tmp_path / "none.csv"))
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert not at.exception
    assert any("python -m mac_core study" in i.value for i in at.info)
