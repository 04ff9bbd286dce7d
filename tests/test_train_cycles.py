"""Start/reset cycles on the Train page (AppTest): no worker thread outlives its training."""

import threading
import time

from streamlit.testing.v1 import AppTest


def _workers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "mac-lab-worker"]


def test_twenty_start_reset_cycles_leak_no_threads(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.query_params.update({"map": "paper-6x6", "t_max": "8", "seeds": "2", "budget": "500000000"})
    at.run()
    at.switch_page("app_pages/train.py").run()
    before = threading.active_count()
    for _ in range(20):
        at.button(key="train_start").click().run()
        assert at.session_state["worker"].running
        assert len(_workers()) == 1
        at.button(key="train_reset").click().run()
        assert not at.exception, at.exception
        assert _workers() == [], "Reset left a worker thread running"
    deadline = time.monotonic() + 10  # AppTest's own script threads end shortly after a run
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.1)
    assert threading.active_count() <= before, [t.name for t in threading.enumerate()]
