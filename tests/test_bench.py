"""`python -m mac_core bench --markdown` (docs/benchmarks.md) and `tools/compare_commits.py`, without timing anything."""

import os
import pathlib
import re
import subprocess
import sys

import pytest

from mac_core import bench

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIGURES = {
    "mac": dict(reference=6_700.0, fast_wall=9.5e6, fast_cpu=24.2e6),
    "vanilla": dict(reference=4_600.0, fast_wall=7.0e6, fast_cpu=21.2e6),
    "train": {"mac": (8.0e6, 9.1e6), "vanilla": (7.0e6, 8.3e6)},
    "train_budget": 10_000_000,
    "trainer_1_threads": 17.4e6,
    "trainer_2_threads": 28.9e6,
    "compile_s": 14.2,
    "cached_startup_s": 0.41,
    "record_states": [99, 399, 899, 3599],
    **{f"record_{s}_s": t for s, t in [(99, 3e-5), (399, 1.3e-4), (899, 3.7e-4), (3599, 3.1e-3)]},
    **{f"dense_record_{s}_s": t for s, t in [(99, 2e-4), (399, 1.1e-2), (899, 0.25)]},
    **{f"tau_{s}_s": t for s, t in [(99, 5e-4), (399, 0.02), (899, 1.2)]},
    "record_growth": 1.31,
    "dense_record_growth": 3.02,
    "python_rate_beside_records": 0.93,
    "J_30x30_s": 0.024,
    "grad_30x30_s": 0.043,
    "diagnose_30x30_s": 0.05,
    "mixing_30x30_s": 0.15,
    "tau_30x30": 570,
    "jstar_30x30_s": 0.052,
}
CLASS = {
    10: dict(
        train_effect=[7.0, 8.0, 9.0, 12.0],
        pause_effect=[2.0, 3.0, 5.0, 6.0],
        freeze=[10.0, 15.0, 23.0],
        samples_per_s=850_000.0,
        rss_idle_mb=251.0,
        rss_train_mb=278.0,
        cpu_server=0.45,
        cpu_browser=1.5,
    )
}


def test_markdown_gives_every_figure_with_its_command_and_the_machine():
    md = bench.markdown(FIGURES, "python -m mac_core bench --markdown", CLASS)
    assert f"{os.cpu_count()} core(s), {bench.cpu_model()}" in md
    for figure in ("6.7 k", "24.2 M (41 ns a sample)", "9.1 M", "8.3 M", "17.4 M", "28.9 M", "14.2 s", "0.41 s"):
        assert figure in md, figure
    rows = {line.split(" | ")[0].strip("| "): line for line in md.splitlines() if re.match(r"\| [\d,]+ \|", line)}
    assert rows["3,599"].split(" | ")[1:] == ["3.10 ms", "not run", "not computed |"]
    assert rows["899"].split(" | ")[1:] == ["0.37 ms", "250 ms", "1.20 s |"]
    assert "S^1.31" in md and "S^3.02" in md and "93%" in md and "τ_mix = 570" in md
    # the learners', the Trainer's, numba's and the class's rows each end with the command that measures them
    measured = [line for line in md.splitlines() if line.startswith("| ") and line.endswith("` |")]
    assert len(measured) == 8
    assert sum(line.endswith("| `python -m mac_core bench` |") for line in measured) == 7
    assert "by `python -m mac_core bench`" in md  # the records' and the exact diagnostics' paragraphs
    assert "| 10 | 8.0 / 12.0 s | 3.0 / 6.0 s | 15.0 / 23.0 s | 0.85 M | 251 → 278 MB | 0.45 cores | 1.50 cores |" in md
    assert "`python tests/load/harness.py --sessions 10 --seconds 20` |" in md
    assert "10 trainings at once in 278 MB (3 MB a training above idle), 0.85 M samples/s" in md
    assert "one training page keeps its browser" not in md  # no class of 1 measured: nothing said about it
    one = {**CLASS[10], "cpu_browser": 0.65}
    md = bench.markdown(FIGURES, "python -m mac_core bench --markdown", {"1": one, "10": CLASS[10]})  # JSON keys
    assert "one training page keeps its browser at 0.65 cores (K = 1)" in md
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b|issue|session \d", md)  # no dates, no history


def test_the_nearest_rank_percentile():
    assert bench._p([5.0, 1.0, 3.0, 2.0, 4.0], 0.5) == 3.0
    assert bench._p([5.0, 1.0, 3.0, 2.0, 4.0], 0.95) == 5.0
    assert bench._p([2.0, 1.0], 0.5) == 1.0


def test_bad_options_get_one_line_naming_the_option(tmp_path, capsys):
    with pytest.raises(SystemExit):
        bench.main(["--markdown", str(tmp_path / "no-such-folder" / "b.md")])
    assert "--markdown: the folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--samples", "10"])
    assert "--samples must be at least 1000" in capsys.readouterr().err


def test_compare_commits_extracts_a_commit_and_names_a_bad_one():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import compare_commits
    finally:
        sys.path.remove(str(ROOT / "tools"))
    try:
        head = compare_commits.checkout("HEAD")
    except SystemExit as e:  # not a git checkout (e.g. an unpacked sdist)
        pytest.skip(str(e))
    assert (head / "mac_core" / "__init__.py").is_file()
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "compare_commits.py"), "no-such-commit-name"],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0 and "Traceback" not in done.stderr
    assert done.stderr.startswith("compare_commits: git rev-parse") and "no-such-commit-name" in done.stderr


def test_the_server_table_reads_the_protocol_harness_figures():
    from mac_core import bench

    r = {
        "train_effect": [0.4, 0.5, 2.5],
        "pause_effect": [0.2, 0.3, 0.4],
        "gap": [1.0, 2.0, 3.5],
        "samples_per_s": [100.0, 100.0, 25.0],
        "rss_train_mb": 296.0,
        "workers_after": 0,
        "errors": [],
        "closed": [],
        "cpu_training": {"server": 1.41, "students": 0.02, "host": 1.9, "others": 0.47},
    }
    lines = bench._server_markdown({30: r}, 30.0)
    row = next(line for line in lines if line.startswith("| 30 |"))
    assert "0.5 / 2.5 s" in row and "0.3 / 0.4 s" in row and "| 3.5 s |" in row  # p50 / p95, nearest rank
    assert "0.33 of the mean" in row and "1.41 cores" in row and "0.47 cores" in row and "| 0 / 0 |" in row
    assert "--protocol --sessions 30 --seconds 30" in row
