"""The protocol-level load test: K students (protocol.Student, no browser) train paper-10x10 with both methods at
once on one server (K = $LOAD_PROTOCOL_SESSIONS, 10 by default, as in CI). Loose bounds, for a shared machine:
every click takes effect within $LOAD_MAX_EFFECT s (20), every readout moves at least every $LOAD_MAX_GAP s (20),
no student starves (each at least 1/5 of the mean samples/s), no Worker thread is left 15 s after all have
gone, RSS stays under 1.5 GB, and no page shows an exception or an error, nor loses its websocket. The figures,
with the issue's bounds, come from `python tests/load/harness.py --protocol --sessions 30`."""

from __future__ import annotations

import os
import pathlib

import pytest
from harness import ARTIFACTS, QUERY, serve
from protocol_load import percentile, protocol_summary, run_protocol_load

pytestmark = [pytest.mark.load]
HERE = pathlib.Path(__file__).resolve().parent


def test_protocol_students_training_at_once_stay_responsive():
    k = int(os.environ.get("LOAD_PROTOCOL_SESSIONS", "10"))
    max_effect = float(os.environ.get("LOAD_MAX_EFFECT", "20"))
    max_gap = float(os.environ.get("LOAD_MAX_GAP", "20"))
    count = ARTIFACTS / "load-protocol-worker-count.txt"
    ARTIFACTS.mkdir(exist_ok=True)
    count.unlink(missing_ok=True)
    env = {
        "MACLAB_WORKER_COUNT": str(count),
        "PYTHONPATH": os.pathsep.join([str(HERE / "servertrace"), os.environ.get("PYTHONPATH", "")]),
    }
    with serve(env=env, log_name="load-protocol-streamlit.log") as (url, proc):
        r = run_protocol_load(url, proc, k, float(os.environ.get("LOAD_SECONDS", "10")), QUERY, count)
    print("\n" + protocol_summary(r))
    assert r["errors"] == [] and r["closed"] == [], (r["errors"][:3], r["closed"][:3])
    assert percentile(r["train_effect"], 0.95) <= max_effect, r["train_effect"]
    assert percentile(r["pause_effect"], 0.95) <= max_effect, r["pause_effect"]
    assert r["moved_after_pause"] == 0, "a readout moved after Pause"
    assert percentile(r["gap"], 0.95) <= max_gap, r["gap"]
    mean = sum(r["samples_per_s"]) / k
    assert min(r["samples_per_s"]) >= mean / 5, r["samples_per_s"]
    assert r["workers_after"] == 0, "Worker threads were left after every student had gone"
    assert r["rss_train_mb"] <= 1500
