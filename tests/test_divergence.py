"""Runs never die with a traceback : every step size the controls or a link accept either trains
or stops its run with a reason naming what diverged and when; the recorded metrics stay finite."""

from __future__ import annotations

import itertools
import json
import math
import re
import time

import numpy as np
import pytest
from app_charts import chart_specs
from streamlit.testing.v1 import AppTest

from mac_core.learning import learners
from mac_core.learning.config import TrainConfig
from mac_core.learning.learner_state import EXPLODE, STATUS_EXPLODED
from mac_core.learning.trainer import Trainer

LARGEST = 1000.0  # TrainConfig accepts step sizes in (0, 1000]; the page's sliders stop at 1.0
STEP_SIZES = [
    (LARGEST, LARGEST, LARGEST),
    (0.005, 0.005, LARGEST),
    (0.005, LARGEST, 0.005),
    (1.0, 1.0, 1.0),  # the largest the sliders offer
]
SETTINGS = [
    (m, opt, sched, feat)
    for m, opt, sched, feat in itertools.product(
        ("mac", "vanilla"), ("sgd", "adagrad"), ("constant", "theory"), ("tabular", "coords")
    )
    if not (opt == "adagrad" and sched == "theory")
]


def _finite_table(tr: Trainer) -> bool:
    t = tr.table()
    return (
        all(np.isfinite(t[c]).all() for c in t if c not in ("method", "tau_mix")) and not np.isnan(t["tau_mix"]).any()
    )


@pytest.mark.parametrize("lrs", STEP_SIZES, ids=lambda x: "-".join(f"{v:g}" for v in x))
@pytest.mark.parametrize("setting", SETTINGS, ids="-".join)
def test_largest_step_sizes_train_or_stop_with_a_reason(setting, lrs):
    method, opt, sched, feat = setting
    cfg = TrainConfig(
        map="paper-6x6",
        method=method,
        optimizer=opt,
        schedule=sched,
        features=feat,
        lr_actor=lrs[0],
        lr_critic=lrs[1],
        lr_reward=lrs[2],
        seeds=(0, 1),
        budget=50_000,
        record_points=20,
        tau_points=5,
    )
    tr = Trainer(cfg)
    tr.advance(50_000)
    assert tr.done and _finite_table(tr)
    for run in tr.runs:
        if run.stop_reason:
            m = re.fullmatch(
                r"the (reward tracker η|critic ω|actor θ)(?: and the (?:critic ω|actor θ))* diverged at "
                r"sample ([\d,]+): .*keeps it bounded",
                run.stop_reason,
            )
            assert m, run.stop_reason
            assert int(m.group(2).replace(",", "")) == run.state.samples
            assert run.records.columns["samples"][-1] <= run.state.samples
        else:
            assert run.state.samples >= cfg.budget


def test_the_named_part_is_the_one_that_diverged():
    """Only the reward tracker's step is huge: η is named, with its setting, and the state kept is the
    last good one (every |value| within the bound)."""
    cfg = TrainConfig(map="paper-6x6", method="both", lr_reward=LARGEST, seeds=(0,), budget=10_000, record_points=20)
    tr = Trainer(cfg)
    tr.advance(10_000)
    for run in tr.runs:
        assert run.stop_reason.startswith("the reward tracker η diverged at sample "), run.stop_reason
        assert "reward-tracker step size γ (lr_reward)" in run.stop_reason
        assert abs(run.state.eta) <= EXPLODE
        # the iteration after the last good state really sends η past the bound: replay it by hand
        probe = run.state.copy()
        probe.status = 0
        assert learners.run(tr.mdp, run.cfg, tr.phi, probe, 10**12, 1) == 0
        assert probe.status == STATUS_EXPLODED and probe.extra["diverged"] == ["eta"]
        np.testing.assert_array_equal(probe.rng, run.state.rng)  # the stream is left where the iteration began


def test_diverged_parts_names_each_part():
    ok = np.zeros(3)
    assert learners.diverged_parts(0.0, ok, ok) == []
    assert learners.diverged_parts(2e6, ok, ok) == ["eta"]
    assert learners.diverged_parts(0.0, np.array([np.nan]), np.array([[3e6]])) == ["omega", "theta"]


def test_a_diverging_run_shows_its_reason_on_the_page_and_no_nan_on_a_chart(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.query_params.update(
        {
            "map": "paper-6x6",
            "lr_actor": "1000",
            "lr_critic": "1000",
            "lr_reward": "1000",
            "seeds": "2",
            "budget": "100000",
            "record_points": "20",
        }
    )
    at.run()
    at.switch_page("app_pages/train.py").run()
    assert not at.warning, [w.value for w in at.warning]  # the link's step sizes are accepted
    next(b for b in at.button if b.key == "train_start").click().run()
    worker = at.session_state["worker"]
    deadline = time.monotonic() + 60
    while worker.running and time.monotonic() < deadline:
        time.sleep(0.05)
    at.run()
    assert not at.exception and not at.error, [e.value for e in at.error]
    reasons = [w.value for w in at.warning if "diverged at sample" in w.value]
    assert len(reasons) == 4, reasons
    for r in reasons:  # each names what diverged and the setting to turn down
        assert re.search(r"the (reward tracker η|critic ω|actor θ).* diverged at sample [\d,]+: ", r), r
        assert re.search(r"\((lr_reward|lr_critic|lr_actor)\) keeps it bounded$", r), r
    specs = chart_specs(at)
    assert len(specs) >= 4, len(specs)  # the main chart, the panels, the rollouts, the grids
    for spec in specs:
        for trace in spec["data"]:
            for axis in ("x", "y"):
                values = trace.get(axis) or []
                if isinstance(values, dict):  # a typed array
                    continue
                assert not any(isinstance(v, float) and math.isnan(v) for v in values), trace.get("name")
        assert "NaN" not in json.dumps(spec)


def test_non_finite_exact_metrics_stop_the_run_naming_them():
    tr = Trainer(TrainConfig(map="paper-6x6", method="mac", seeds=(0,), budget=10_000, record_points=20))
    real = tr.recorder
    tr.recorder = lambda *a: (math.nan, *real(*a)[1:])
    tr.advance(10_000)
    (run,) = tr.runs
    assert (
        run.stop_reason.startswith("the exact metrics diverged at sample ") and ": J of the policy" in run.stop_reason
    )
    assert len(run.records.columns["J"]) == 1 and _finite_table(tr)  # only the first, good record
    # named at the first record point that failed (500 samples, one rollout past it), not a later one
    assert 500 <= int(re.search(r"at sample ([\d,]+)", run.stop_reason)[1].replace(",", "")) < 1_000
