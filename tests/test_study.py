"""The study's summary and the Findings page: verdicts, best settings, ratios and one-click configs."""

import math
import os
import pathlib

import pytest
from streamlit.testing.v1 import AppTest

from mac_core.experiments import robustness, study
from mac_core.experiments.sweep import COLUMNS
from mac_core.model.grid import PRESETS
from mac_core.presentation import study_report

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _row(**kw):
    row = {k: "" for k in COLUMNS}
    row.update(
        map="paper-6x6",
        tau_mix_uniform="23.0",
        j_star="0.1",
        protocol="paper",
        phase="report",
        rollout_start="continue",
        episode_length="0",
        optimizer="sgd",
        schedule="constant",
        budget="1000000",
        lr_actor="0.01",
        auc_j_ratio="0.5",
        samples_to_50="",
        samples_to_90="",
        collapsed_at="",
    )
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
    assert rest["verdict"] == "no clear difference"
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
    assert {f["part"] for f in findings} == {"A", "B", "B′", "C"}
    robust = robustness.read_table(study.ROBUSTNESS_CSV)
    assert {(r["method"], r["formulation"]) for r in robust} == {
        (m, f) for m in ("mac", "vanilla") for f in study.FORMULATION_NAMES
    }
    for f in findings:
        study.finding_config(f)  # every row opens
        assert study_report.sentence(f)
    figs = study_report.figures(findings)
    assert figs["regime-map"].layout.xaxis.title.text and figs["regime-map"].layout.yaxis.title.text
    assert len(figs["regime-map-restart-3M"].data) >= 1  # part B′ has points
    assert len(study_report.headlines(findings)) >= 6


def test_findings_page_opens_every_headline_in_train_with_the_studys_setting_and_seeds(app_path):
    from mac_core.serving.links import LINK_FIELDS

    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    for i, row in enumerate(study_report.headlines(study.read_findings())):
        at.switch_page("app_pages/findings.py").run()
        assert not at.exception
        at.button(key=f"findings_open_{i}").click().run()
        assert not at.exception
        cfg = study.finding_config(row)
        ss = at.session_state
        # the Train page builds its config from these controls (seeds 0 .. n-1 from the Seeds box)
        assert {k: ss[k] for k in LINK_FIELDS} == {k: getattr(cfg, k) for k in LINK_FIELDS}, i
        assert tuple(range(ss["seeds"])) == cfg.seeds == study.study_seeds(row), i
        assert ss["grid_spec"] == cfg.grid_spec(), i


def test_a_restart_headline_opens_lesson_3s_step_whose_t_max_reaches_the_goal(app_path):
    from mac_core.presentation.lessons import LESSONS

    heads = study_report.headlines(study.read_findings())
    i = next(i for i, h in enumerate(heads) if h["map"] == "paper-10x10" and h["formulation"] == "restart")
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert [b.key for b in at.button if b.key.startswith("findings_lesson_")] == [
        f"findings_lesson_{k}" for k, h in enumerate(heads) if h["formulation"] == "restart"
    ]
    at.button(key=f"findings_lesson_{i}").click().run()
    assert not at.exception
    li, lk, _ = study_report.restart_lesson(heads[i])
    step = LESSONS[li].steps[lk]
    assert at.session_state["lesson_at"] == (li, lk) and at.session_state["t_max"] == step.train.t_max == 256
    assert step.train.t_max >= step.grid.shortest_path() > int(heads[i]["mac_setting"].split()[-1])
    assert any(step.title in m.value for m in at.sidebar.markdown)  # the lesson's guide beside the run


def test_each_headline_leads_with_its_takeaway_and_the_restart_rows_say_what_t_max_must_reach():
    from mac_core.presentation.lessons import calibration

    heads = study_report.headlines(study.read_findings())
    for h in heads:
        text = study_report.sentence(h)
        assert "J*" not in text  # Markdown: an unescaped star would end the bold takeaway early
        text = text.replace("J\\*", "J*")
        assert text.startswith(f"**{h['verdict'][0].upper()}{h['verdict'][1:]}: "), text
        assert text.index("**", 2) < text.index(f"{float(h['mac_final']):.3f}")  # the takeaway, then the numbers
        restart = h["formulation"] == "restart"
        assert ("T_max must reach the goal" in text) == restart
        if restart:
            _, _, name = study_report.restart_lesson(h)
            cal = calibration(name)
            assert f"MAC reaches {cal.final['mac'].mean():.2f} J* while vanilla stays at " in text
            assert f"{cal.final['vanilla'].mean():.3f}." in text
    # the paper's T_max does not reach the goal from S on either paper grid: both restart rows of part A say so
    paper_restart = [h for h in heads if h["part"] == "A" and h["formulation"] == "restart"]
    assert {h["map"] for h in paper_restart} == set(study.PAPER_GRIDS)
    for h in paper_restart:
        assert study_report.goal_out_of_reach(h)
        assert "the paper's T_max" in study_report.takeaway(h) and "uniform policy's J" in study_report.takeaway(h)
    # a T_max that reaches the goal is not said to fall short
    reach = next(h for h in heads if h["part"] == "B" and h["formulation"] == "restart")
    assert not study_report.goal_out_of_reach(reach) and "shorter than" not in study_report.takeaway(reach)
    short = {**reach, "mac_setting": "T_max 8", "vanilla_setting": "N 3"}
    assert study_report.goal_out_of_reach(short) and "shorter than the 10 steps" in study_report.takeaway(short)
    # the uniform policy's J is claimed only where both methods ended there
    moved = {**paper_restart[0], "mac_final": "0.5"}
    assert "uniform policy" not in study_report.takeaway(moved)


def test_every_verdict_of_the_findings_table_is_one_of_the_train_pages_words():
    from mac_core.experiments.verdict import SENTENCES

    assert set(study.VERDICTS) == set(SENTENCES.values())
    assert {f["verdict"] for f in study.read_findings()} <= set(study.VERDICTS)
    text = " ".join(study_report.reproduction(study.read_findings()).split())
    assert "level" not in text.replace("level j", "").replace("level rule", "").replace("levels", "")


def test_findings_page_without_a_table_says_how_to_make_it(app_path, monkeypatch, tmp_path):
    monkeypatch.setattr(study, "FINDINGS_CSV", str(tmp_path / "none.csv"))
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert not at.exception
    assert any("python -m mac_core study" in i.value for i in at.info)


# -- REPRODUCTION.md is the report of the committed findings table ------------------------------------------
def _findings_with(**changes):
    """The committed findings with some fields of some rows changed: {(part, map, protocol, formulation,
    budget): {field: value}}."""
    out = []
    for f in study.read_findings():
        key = (f["part"], f["map"], f["protocol"], f["formulation"], int(f["budget"]))
        out.append({**f, **changes.get("rows", {}).get(key, {})})
    return out


def test_reproduction_md_is_the_report_of_the_committed_findings(tmp_path, monkeypatch):
    from mac_core.__main__ import main

    monkeypatch.chdir(tmp_path)
    assert main(["study", "--report-only", "--no-png"]) == 0
    written = (tmp_path / "REPRODUCTION.md").read_text(encoding="utf-8")
    committed = (ROOT / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert written == committed, "REPRODUCTION.md is stale: run python -m mac_core study --report-only"


def test_the_report_prose_follows_the_findings():
    findings = study.read_findings()
    text = study_report.reproduction(findings)
    # every regime finding the prose cites by its two finals carries the verdict its table row has
    for f in findings:
        if f["part"] in ("B", "B′") and f["ratio_bound"] not in ("=", "<", ">"):
            pm = f"{study_report._pm(f, 'mac')} vs {study_report._pm(f, 'vanilla')} J*, "
            cited = [v for v in study.VERDICTS if f"{f['map']} ({pm}{v})" in " ".join(text.split())]
            assert cited == [f["verdict"]], (f["part"], f["map"], f["formulation"], cited)
    # change the data, and the prose changes with it: a made-up MAC lead on 6×6 at the paper's budget
    key = ("A", "paper-6x6", "paper", "continue", 3_000_000)
    changed = _findings_with(rows={key: {"mac_final": "0.9991", "mac_final_ci": "0.0001", "verdict": "MAC ahead"}})
    text = " ".join(study_report.reproduction(changed).split())
    assert "6×6 at 3M: MAC 0.999 ± 0.000 vs vanilla 0.983 ± 0.002 J*, MAC ahead" in text
    assert "**Continue (the paper's formulation): an edge at the paper's budget that is gone at 5× it.**" in text
    assert "level in all 8" not in text  # the disagreement section's tally of the continue cells moved too


def test_part_b_prime_is_in_the_findings_table_and_its_text_agrees_with_its_table():
    b3 = [f for f in study.read_findings() if f["part"] == "B′"]
    assert {f["formulation"] for f in b3} == {"restart"} and len(b3) == len(study.REGIME_GRIDS)
    table = study_report.regime_table(b3 + [], "B′")
    four = next(f for f in b3 if f["map"] == "four-rooms")
    row = next(line for line in table.splitlines() if line.startswith("| four-rooms |"))
    assert row.endswith(f"| {four['verdict']} |")
    text = " ".join(study_report.reproduction(study.read_findings()).split())
    assert (
        f"four-rooms ({study_report._pm(four, 'mac')} vs {study_report._pm(four, 'vanilla')} J*, {four['verdict']})"
        in text
    )
    assert "neither learns" not in text
    assert "medians over" not in text  # the tables' headers say which columns are means and which medians


@pytest.mark.slow
def test_quick_study_writes_only_under_out(tmp_path):
    import hashlib
    import subprocess
    import sys

    def snapshot():
        files = subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.split()
        return {p: hashlib.sha256((ROOT / p).read_bytes()).hexdigest() for p in files if (ROOT / p).is_file()}

    before = snapshot()
    out = tmp_path / "q"
    done = subprocess.run(
        [sys.executable, "-m", "mac_core", "study", "--quick", "--out", str(out), "--workers", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert snapshot() == before, "study --quick changed a file of the repository"
    findings = study.read_findings(str(out / "findings.csv"))
    assert {f["part"] for f in findings} == {"A", "B", "B′", "C"}
    robust = robustness.read_table(str(out / "robustness.csv"))
    assert {(r["method"], r["formulation"]) for r in robust} == {
        (m, f) for m in ("mac", "vanilla") for f in study.FORMULATION_NAMES
    }
    assert (out / "tables.md").is_file()
    # part N: part A with the authors' networks, its findings beside the findings table, opened with them
    networks = study.read_findings(study.networks_path(str(out / "findings.csv")))
    assert {(f["part"], f["map"]) for f in networks} == {("A", g) for g in study.PAPER_GRIDS}
    assert {study.finding_config(f).features for f in networks} == {"mlp"}
    # the plan's count is what ran
    size = study.plan_size(study.plan(quick=True))
    for part, path in (
        ("A", out / "sweep.csv"),
        ("B", out / "regime" / "sweep.csv"),
        ("B′", out / "regime-restart-3M" / "sweep.csv"),
        ("C", out / "regime-reach" / "sweep.csv"),
        ("N", out / study.NETWORKS_DIR / "sweep.csv"),
    ):
        rows = study.read_rows(str(path))
        assert (len(rows), sum(int(r["budget"]) for r in rows)) == size[part], part


@pytest.mark.slow
def test_the_built_wheel_carries_the_findings_and_the_findings_page_shows_them(tmp_path):
    """Build the wheel from a copy of the package, install it in a fresh venv and open the Findings page there,
    from a folder that holds the app but not the repository's mac_core."""
    import shutil
    import subprocess
    import sys
    import zipfile

    src = tmp_path / "src"
    shutil.copytree(ROOT / "mac_core", src / "mac_core", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(src), "-w", str(tmp_path / "dist")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("mac_lab-*.whl")
    assert "mac_core/data/findings.csv" in zipfile.ZipFile(wheel).namelist()

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    python = str(venv / "bin" / "python")
    subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True, timeout=300)

    app = tmp_path / "app"
    shutil.copytree(ROOT / "app_pages", app / "app_pages", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "ui", app / "ui", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "app_script.py", app / "app_script.py")
    script = """
import mac_core, sys
from streamlit.testing.v1 import AppTest
from mac_core.experiments import study
from mac_core.presentation import study_report
assert "site-packages" in mac_core.__file__, mac_core.__file__
at = AppTest.from_file("app_script.py", default_timeout=120)
at.run()
at.switch_page("app_pages/findings.py").run()
assert not at.exception, at.exception
shown = [m.value for m in at.markdown]
heads = study_report.headlines(study.read_findings())
assert heads and all(study_report.sentence(h) in shown for h in heads), "a headline is missing"
assert not [i.value for i in at.info if "No study table yet" in i.value], "the page says it has no findings table"
print(len(heads), mac_core.__file__)
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    ran = subprocess.run([python, "-c", script], cwd=app, capture_output=True, text=True, timeout=600, env=env)
    assert ran.returncode == 0, ran.stdout[-1000:] + ran.stderr[-3000:]
    assert str(venv) in ran.stdout


@pytest.mark.slow
def test_report_only_draws_the_figures_the_report_links(tmp_path):
    import re

    from PIL import Image

    info = study_report.write_report(study.FINDINGS_CSV, str(tmp_path / "R.md"), str(tmp_path / "png"))
    linked = re.findall(r"\]\(png/([\w-]+\.png)\)", (tmp_path / "R.md").read_text(encoding="utf-8"))
    assert sorted(linked) == sorted(os.path.basename(p) for p in info["figures"])
    for path in info["figures"]:
        assert Image.open(path).size == (study_report.FIGURE_SIZE["width"], study_report.FIGURE_SIZE["height"])


@pytest.mark.slow
def test_a_run_of_part_n_alone_writes_the_networks_table_and_leaves_the_findings_table(tmp_path):
    import shutil

    from mac_core.__main__ import main

    findings = tmp_path / "data" / "findings.csv"
    findings.parent.mkdir()
    shutil.copy(study.FINDINGS_CSV, findings)
    before = findings.read_bytes()
    args = ["study", "--quick", "--parts", "N", "--out", str(tmp_path / "out"), "--workers", "1"]
    assert main([*args, "--findings", str(findings)]) == 0
    assert findings.read_bytes() == before, "a run of part N alone rewrote the findings table"
    networks = study.read_findings(study.networks_path(str(findings)))
    assert {(f["part"], f["map"]) for f in networks} == {("A", g) for g in study.PAPER_GRIDS}
    assert not (tmp_path / "out" / "sweep.csv").exists()  # no tabular part ran


def test_part_c_grids_have_a_goal_five_steps_from_s_and_their_mixing_times_span_30_times():
    from mac_core.experiments.sweep import STUDY_GRIDS

    near = [g for g in study.GRIDS_C if g not in study.PAPER_GRIDS]
    assert near and all(STUDY_GRIDS[g].shortest_path() == 5 for g in near)
    assert STUDY_GRIDS["four-rooms-near"].shape == PRESETS["four-rooms"].shape  # the preset, its goal moved
    taus = {f["map"]: float(f["tau_mix_uniform"]) for f in study.read_findings() if f["part"] == "C"}
    assert set(taus) == set(study.GRIDS_C)
    assert max(taus.values()) >= 30 * min(taus.values())
    assert list(study.GRIDS_C) == sorted(study.GRIDS_C, key=taus.get)  # fastest-mixing first, as documented


def test_the_threats_say_how_many_of_macs_part_c_episode_runs_collapsed_where_its_ratio_is_a_bound():
    findings = study.read_findings()
    bounds = [f for f in findings if f["part"] == "C" and f["formulation"] == "episodes" and f["ratio_bound"] == "<"]
    assert bounds and all(float(f["mac_final"]) < 0.9 for f in bounds)
    text = " ".join(study_report.reproduction(findings).split())
    collapsed, runs = sum(int(f["mac_collapsed"]) for f in bounds), sum(int(f["seeds"]) for f in bounds)
    assert f"never reached 0.9 J* on {len(bounds)} of {len(study.GRIDS_C)} grids" in text
    assert f"{collapsed} of its {runs} runs there collapsed" in text and collapsed > runs / 2
    reached = [{**f, "ratio_bound": "="} if f in bounds else f for f in findings]
    assert "MAC's best setting never reached" not in study_report.reproduction(reached)
