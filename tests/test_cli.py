import csv
import subprocess
import sys


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "mac_core", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_reproduce_fig1a_tiny_budget(tmp_path):
    out = _run("reproduce", "fig1a", "--budget", "20000", "--seeds", "0", "1", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "J* = 0.10000" in out.stdout
    rows = list(csv.DictReader((tmp_path / "fig1a.csv").open()))
    assert {r["method"] for r in rows} == {"mac", "vanilla"}
    assert {r["seed"] for r in rows} == {"0", "1"}
    html = (tmp_path / "fig1a.html").read_text()
    assert "plotly" in html.lower() and len(html) > 1_000_000  # self-contained: plotly.js inlined
    assert '"t_max": 8' in (tmp_path / "fig1a.config.json").read_text()


def test_train_options_and_bad_values(tmp_path):
    out = _run(
        "train",
        "--map",
        "paper-6x6",
        "--method",
        "mac",
        "--budget",
        "5000",
        "--seeds",
        "3",
        "--t-max",
        "4",
        "--out",
        str(tmp_path),
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "train.csv").exists()
    bad = _run("train", "--t-max", "12", "--out", str(tmp_path))
    assert bad.returncode == 2 and "t_max: must be a power of two" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_help_comes_from_the_config_docstrings():
    out = _run("train", "--help")
    assert out.returncode == 0
    assert "maximum rollout length T_max" in out.stdout
