"""The load test: K sessions (one Chromium) train paper-10x10 with both methods at once on one server.

K = $LOAD_SESSIONS (3 by default, as in CI; a class of ten: `LOAD_SESSIONS=10 python -m pytest tests/load -s`,
or `python tests/load/harness.py --sessions 10` for the figures alone). It asserts what a class
would notice: every click takes effect, every readout keeps moving, no page breaks or reconnects, and the
server's threads return to their idle count once the sessions close. The click-to-effect and freeze bounds
are $LOAD_MAX_EFFECT / $LOAD_MAX_FREEZE seconds (60 s by default: a shared machine is not a benchmark; the
targets for a class, 2 s and 3 s at K = 10, are for a quiet machine: LOAD_SESSIONS=10 LOAD_MAX_EFFECT=2
LOAD_MAX_FREEZE=3).
"""

from __future__ import annotations

import os
import shutil

import pytest
from harness import in_thread, launch, percentile, run_load, serve, summary

pytestmark = [pytest.mark.browser, pytest.mark.load]


def _load(k: int) -> dict:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = launch(p)
        try:
            with serve(log_name="load-streamlit.log") as (url, proc):
                return run_load(browser, url, proc, k, float(os.environ.get("LOAD_SECONDS", "8")))
        finally:
            browser.close()


def test_sessions_training_at_once_stay_responsive():
    if shutil.which("chromium") is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("the load test is required in CI: chromium is not on PATH")
        pytest.skip("chromium is not on PATH (apt-get install -y chromium)")
    k = int(os.environ.get("LOAD_SESSIONS", "3"))
    max_effect = float(os.environ.get("LOAD_MAX_EFFECT", "60"))
    max_freeze = float(os.environ.get("LOAD_MAX_FREEZE", "60"))
    r = in_thread(lambda: _load(k))
    print("\n" + summary(r))
    assert r["exceptions"] == 0 and r["frontend_errors"] == 0
    assert r["reconnects"] == 0, "a page's websocket dropped"
    assert percentile(r["train_effect"], 0.95) <= max_effect, r["train_effect"]
    assert percentile(r["pause_effect"], 0.95) <= max_effect, r["pause_effect"]
    assert max(r["freeze"]) <= max_freeze, r["freeze"]
    assert r["threads_after"] <= r["threads_idle"], "the server kept threads after the sessions closed"
