"""The sweep engine: expansion, rows, resuming, the fair protocol, Dask; Results.samples_to / auc; collapse."""

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from mac_core.experiments import sweep
from mac_core.learning.config import TrainConfig
from mac_core.learning.records import collapse_rule
from mac_core.learning.trainer import Results, train
from mac_core.presentation import figures

TINY = dict(map=["paper-6x6"], budget=[20_000])


def test_expand_is_the_product_with_duplicates_folded():
    runs = sweep.expand({**TINY, "method": ["mac", "vanilla"], "t_max": [8, 16], "vanilla_rollout": [2, 4]}, [0, 1])
    kinds = sorted((r["config"]["method"], r["config"]["t_max"], r["config"]["vanilla_rollout"]) for r in runs)
    # MAC reads T_max, not N; vanilla with a fixed N reads N, not T_max: 2 + 2 settings × 2 seeds
    assert len(runs) == 8
    assert sorted(set(kinds)) == [("mac", 8, 0), ("mac", 16, 0), ("vanilla", 16, 2), ("vanilla", 16, 4)]
    assert len({r["run_id"] for r in runs}) == 8
    both = sweep.expand({**TINY, "method": ["both"], "lr": [0.1], "formulation": ["episodes"]}, [3])
    assert [r["config"]["method"] for r in both] == ["mac", "vanilla"]
    assert all(r["config"]["lr_critic"] == 0.1 and r["config"]["episode_length"] == 200 for r in both)


def test_expand_rejects_unknown_options():
    with pytest.raises(ValueError, match="^colour"):
        sweep.expand({"colour": ["red"]}, [0])
    with pytest.raises(ValueError, match="^formulation"):
        sweep.expand({"formulation": ["sideways"]}, [0])


def test_protocols_set_their_fields_and_options_override():
    (run,) = sweep.expand({"map": ["paper-10x10"], "method": ["mac"]}, [0], protocol="authors-code")
    c = run["config"]
    assert (c["optimizer"], c["mlmc_variant"], c["episode_length"], c["lr_actor"]) == (
        "adagrad-mac",
        "reference-code",
        200,
        0.005,
    )
    (run,) = sweep.expand({"map": ["paper-10x10"], "method": ["mac"], "formulation": ["restart"]}, [0], "authors-code")
    assert (run["config"]["episode_length"], run["config"]["rollout_start"]) == (0, "restart")


def test_a_rows_config_reads_back_the_rows_settings():
    """`row_config` is `_describe` read backwards: every setting column of a row survives the round trip
    (the per-method optimiser of adagrad-mac, vanilla's default N, MAC's level rule, a study grid)."""
    runs = sweep.expand(
        {"map": ["paper-6x6", "sticky-corridor-20"], "method": ["both"], "vanilla_rollout": [0, 4], "t_max": [8]},
        [2],
        protocol="authors-code",
    )
    runs += sweep.expand({**TINY, "method": ["both"], "formulation": ["restart"], "lr": [0.3]}, [1], "paper")
    assert {r["config"]["optimizer"] for r in runs} == {"adagrad-mac", "sgd"}
    for run in runs:
        c = run["config"]
        row = {**sweep._describe(run), "seed": c["seeds"][0]}
        row.update({k: c[k] for k in ("lr_actor", "lr_critic", "lr_reward")})
        back = {"config": sweep.row_config(row).to_dict(), "map_name": row["map"], "protocol": row["protocol"]}
        assert sweep._describe(back) == sweep._describe(run), row


def test_rows_resume_and_match_a_direct_run(tmp_path, monkeypatch):
    runs = sweep.expand({**TINY, "method": ["mac", "vanilla"], "formulation": ["continue", "restart"]}, [5])
    rows = sweep.run_sweep(runs, str(tmp_path), workers=1, progress=False)
    assert len(rows) == 4
    with open(tmp_path / "sweep.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == sweep.COLUMNS
    # a row's numbers are those of the same config trained directly
    row = next(r for r in rows if r["method"] == "vanilla" and r["rollout_start"] == "restart")
    res = train(TrainConfig.from_dict(next(r for r in runs if r["run_id"] == row["run_id"])["config"]))
    assert float(row["final_j_ratio"]) == pytest.approx(res.final("vanilla")[0] / res.j_star, rel=1e-12)
    assert float(row["tau_mix_uniform"]) == 23 and float(row["j_star"]) == pytest.approx(0.1)
    # resuming trains nothing that is done
    calls = []
    monkeypatch.setattr(sweep, "run_one", lambda run: calls.append(run) or pytest.fail("rerun"))
    again = sweep.run_sweep(runs, str(tmp_path), workers=1, progress=False)
    assert calls == [] and [r["run_id"] for r in again] == [r["run_id"] for r in rows]


def test_fair_tunes_each_setting_on_tuning_seeds_and_reports_on_fresh_ones(tmp_path):
    options = {**TINY, "method": ["mac", "vanilla"], "formulation": ["restart"], "vanilla_rollout": [4]}
    rows = sweep.run_fair(options, [0.02, 0.2], [50], [0, 1], str(tmp_path), workers=1, progress=False)
    assert sorted((r["method"], r["seed"]) for r in rows) == [
        ("mac", "0"),
        ("mac", "1"),
        ("vanilla", "0"),
        ("vanilla", "1"),
    ]
    tuned = [r for r in sweep.read_rows(str(tmp_path / "sweep.csv")) if r["phase"] == "tune"]
    assert len(tuned) == 4 and {r["seed"] for r in tuned} == {"50"}
    for method in ("mac", "vanilla"):
        aucs = {float(r["lr_actor"]): float(r["auc_j_ratio"]) for r in tuned if r["method"] == method}
        best = max(aucs, key=lambda lr: (aucs[lr], -lr))
        assert {float(r["lr_actor"]) for r in rows if r["method"] == method} == {best}


def test_cli_sweep_on_two_processes(tmp_path):
    out = tmp_path / "cli"
    cmd = [sys.executable, "-m", "mac_core", "sweep", "--map", "paper-6x6", "--method", "mac", "vanilla"]
    cmd += ["--lr", "0.05", "--seeds", "0", "1", "--budget", "20000", "--out", str(out), "--workers", "2"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "4 runs" in done.stdout
    assert len(sweep.read_rows(str(out / "sweep.csv"))) == 4


def test_dask_local_cluster_runs_the_same_rows(tmp_path):
    import distributed

    runs = sweep.expand({**TINY, "method": ["mac"]}, [0, 1])
    local = sweep.run_sweep(runs, str(tmp_path / "local"), workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = sweep.run_sweep(runs, str(tmp_path / "dask"), scheduler=cluster.scheduler_address, progress=False)
    for a, b in zip(local, remote, strict=True):
        assert (a["run_id"], a["final_j_ratio"], a["auc_j_ratio"]) == (
            b["run_id"],
            b["final_j_ratio"],
            b["auc_j_ratio"],
        )


def test_samples_to_and_auc_on_a_hand_made_table():
    cfg = TrainConfig(map="paper-6x6", method="mac", seeds=(0,), budget=1_000, record_points=20)
    x = np.array([0, 250, 500, 750, 1000])
    J = np.array([0.0, 0.2, 0.6, 0.95, 1.0])  # J* = 1
    table = {"method": np.array(["mac"] * 5, dtype=object), "seed": np.zeros(5, dtype=np.int64), "samples": x, "J": J}
    res = Results(cfg, table, 1.0, {"mac/0": ""})
    assert res.samples_to(0.5)[("mac", 0)] == 500
    assert res.samples_to(0.9)[("mac", 0)] == 750
    assert math.isnan(res.samples_to(1.01)[("mac", 0)])
    # trapezoids: (0.1 + 0.4 + 0.775 + 0.975) × 250 / 1000
    assert res.auc()[("mac", 0)] == pytest.approx(2.25 * 250 / 1000)


def test_collapse_rule():
    assert collapse_rule(0.005, 0.12, 0.0005, 0.004)  # fell below 1% after passing 10%
    assert not collapse_rule(0.005, 0.05, 0.0005, 0.004)  # never passed 10%, still above J0/10
    assert collapse_rule(0.005, 0.05, 0.0003, 0.004)  # locked far below the start
    assert not collapse_rule(0.02, 0.9, 0.002, 0.004)  # still above 1%
    assert not collapse_rule(-0.5, -0.5, -0.05, -0.05)  # the uniform policy loses reward to traps: the start


def test_a_too_large_step_size_is_flagged_collapsed():
    """MAC at step size 0.5 on 6×6 locks onto J ≈ 0 within 50k samples (seeds 0, 1); the flag says when, the
    table's `collapsed` column turns to 1 there and stays, and vanilla at the same step size does not."""
    cfg = TrainConfig(
        map="paper-6x6",
        t_max=8,
        lr_actor=0.5,
        lr_critic=0.5,
        lr_reward=0.5,
        budget=100_000,
        seeds=(0, 1),
        record_points=50,
        tau_points=0,
    )
    res = train(cfg)
    assert set(res.collapsed) == {"mac/0", "mac/1"}
    t = res.table()
    for seed in (0, 1):
        m = (t["method"] == "mac") & (t["seed"] == seed)
        flag, x = t["collapsed"][m], t["samples"][m]
        first = np.argmax(flag == 1)
        assert flag[first:].all() and not flag[:first].any()
        assert x[first] == res.collapsed[f"mac/{seed}"] <= 50_000
        assert t["J"][m][first] < 0.01 * res.j_star
    # on the chart: one × per collapsed run, where it collapsed; and in the CSV
    (marks,) = [tr for tr in figures.learning_figure(t, res.j_star).data if tr.name == "MAC: collapsed"]
    assert sorted(marks.x) == sorted(res.collapsed.values())
    assert res.csv_text().splitlines()[0].endswith(",collapsed")


def test_a_smaller_step_size_avoids_the_collapse():
    """The Train page's collapse warning says "a smaller step size usually avoids it": the collapsing case
    above (MAC at 0.5 on 6×6, seeds 0 and 1) at a tenth of the step size does not collapse and learns."""
    cfg = TrainConfig(
        map="paper-6x6",
        t_max=8,
        lr_actor=0.05,
        lr_critic=0.05,
        lr_reward=0.05,
        budget=100_000,
        seeds=(0, 1),
        record_points=50,
        tau_points=0,
    )
    res = train(cfg)
    assert res.collapsed == {}
    final = res.final("mac") / res.j_star
    assert len(final) == 2 and final.min() > 0.4  # 0.51 and 0.50: learning, not locked near 0
