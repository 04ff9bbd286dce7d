"""Clicks in any order, and sessions that never see each other's runs, in a real browser.

Train twice fast, Reset during Train, Step during Train, leaving the page mid-run and coming back, two tabs of
one app, a browser closed mid-run; two browser contexts training different experiments at once, each run's
numbers equal to a headless `mac_core.train` of the same config. The server gives one training slot
(MACLAB_TRAINING_SLOTS=1, see conftest.py), so the progress label says when trainings take turns: that is
how a test sees a training that should have stopped and did not.
"""

from __future__ import annotations

import csv
import io
import re
import time
import urllib.parse

import pytest
from st_browser import (
    assert_no_exception,
    button,
    click,
    grows,
    poll,
    progress_label,
    samples,
    steady,
    training,
    wait_idle,
)

from mac_core import PRESETS
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.serving.links import LINK_VERSION, config_to_query

pytestmark = pytest.mark.browser

SMALL = f"map=paper-6x6&t_max=8&budget=200000000&seeds=2&v={LINK_VERSION}"
"""4 runs on 6×6 with a budget no test outlasts."""

GRID_LINE = re.compile(r"(Grid|Run on screen):")
"""The Train page's grid line, before a run and with one on screen."""


def _open(page, url: str) -> None:
    page.goto(url)
    wait_idle(page, timeout=60)
    button(page, "train_start").wait_for()


def _nav(page, title: str) -> None:
    """Go to another page by its sidebar link (clicked in the page: the live charts keep the layout moving)."""
    page.locator('[data-testid="stSidebarNav"] a', has_text=title).first.evaluate("a => a.click()")
    page.locator("h1", has_text=title).first.wait_for(timeout=60_000)


def _alone(page, timeout: float = 40.0) -> None:
    """Wait until this page's training is the only one on the server (no 'taking turns' in its label)."""
    poll(
        lambda: "running" in (lb := progress_label(page)) and "taking turns" not in lb,
        timeout,
        "the other trainings on the server to stop",
    )


def _paused(page) -> int:
    """The page shows 'paused' and its number stays put; returns the number."""
    poll(lambda: "paused" in progress_label(page), 30, "the label to say paused")
    n = steady(page)
    time.sleep(1.0)
    assert samples(page) == n, "the progress number changed after the training was paused"
    return n


def test_train_pressed_twice_fast_runs_one_worker(page, app_url):
    _open(page, f"{app_url}/train?{SMALL}")
    button(page, "train_start").evaluate("b => { b.click(); setTimeout(() => b.click(), 60); }")  # a double click
    training(page)
    grows(page)
    _alone(page)  # a second worker would be a second training taking turns
    click(page, "train_pause")
    _paused(page)
    click(page, "train_start")  # and again after a pause: resumes, one worker
    grows(page)
    _alone(page)
    click(page, "train_start")  # Train while running: still one
    time.sleep(2.0)
    grows(page)
    _alone(page)
    click(page, "train_pause")
    _paused(page)
    assert_no_exception(page)
    click(page, "train_reset")


def test_a_pause_reruns_the_page_once_and_a_finished_run_once(page, app_url):
    """A Pause's own rerun redraws the page; the poller, told the run was stopped rather than ended, adds none,
    and the verdict's timer goes with the run. A run that reaches its budget is redrawn once more, by the
    poller's trigger. Counted in the page's websocket messages, in order: the script runs the server reports
    finished after the click's rerun request."""
    from streamlit.proto.BackMsg_pb2 import BackMsg
    from streamlit.proto.ForwardMsg_pb2 import ForwardMsg

    events: list[str] = []

    def received(payload):
        data = payload if isinstance(payload, bytes) else payload.encode("latin1")
        if ForwardMsg.FromString(data).WhichOneof("type") == "script_finished":
            events.append("finished")

    def sent(payload):
        data = payload if isinstance(payload, bytes) else payload.encode("latin1")
        msg = BackMsg.FromString(data)
        if msg.WhichOneof("type") == "rerun_script":
            widgets = msg.rerun_script.widget_states.widgets
            events.extend(w.id.rsplit("-", 1)[-1] for w in widgets if w.trigger_value)

    page.on("websocket", lambda ws: (ws.on("framereceived", received), ws.on("framesent", sent)))

    def runs_after(click_key: str) -> int:
        page.wait_for_timeout(3000)  # (Playwright hands over the frames while it is called)
        return events[events.index(click_key) :].count("finished")

    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    training(page)
    grows(page)
    page.wait_for_timeout(1000)  # (the verdict's timer, 5 s, does not fire before the Pause)
    click(page, "train_pause")
    _paused(page)
    assert runs_after("train_pause") == 1, events
    click(page, "train_reset")
    wait_idle(page, timeout=60)
    events.clear()
    _open(page, f"{app_url}/train?map=paper-6x6&t_max=8&budget=3000000&seeds=1&v={LINK_VERSION}")
    click(page, "train_start")
    poll(lambda: "finished" in progress_label(page), 120, "the run to finish")
    poll(lambda: button(page, "train_start").inner_text().strip() == "Train a fresh run", 30, "the finished buttons")
    assert 2 <= runs_after("train_start") <= 3, events  # the click's, the trigger's (and at most a verdict's)
    assert_no_exception(page)


def test_reset_during_train_drops_the_runs_and_stops_the_worker(page, app_url):
    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    training(page)
    before = grows(page)
    click(page, "train_reset")
    page.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for(timeout=30_000)
    poll(lambda: samples(page) == -1, 30, "the progress number to disappear")
    # a fresh start from zero; the old worker gone (else two trainings would take turns)
    click(page, "train_start")
    fresh = training(page)
    assert fresh < before + 50_000_000
    _alone(page)
    click(page, "train_pause")
    _paused(page)
    assert_no_exception(page)
    click(page, "train_reset")


def test_step_during_train_pauses_then_steps(page, app_url):
    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    training(page)
    grows(page)
    click(page, "train_step")
    stepped = _paused(page)
    click(page, "train_step")  # one more iteration of each run: a few samples, then still
    poll(lambda: samples(page) != stepped, 30, "Step to add samples")
    after = _paused(page)
    assert 0 < after - stepped <= 1_000
    assert_no_exception(page)
    click(page, "train_reset")


def test_leaving_the_page_mid_run_and_coming_back(page, app_url):
    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    before = training(page)
    _nav(page, "Grid builder")
    time.sleep(2.0)
    _nav(page, "Train & compare")
    # with a run on screen the grid line names it ("Run on screen: paper-6x6 …")
    assert "paper-6x6" in page.locator('[data-testid="stCaptionContainer"]', has_text=GRID_LINE).first.inner_text()
    back = training(page)  # the run kept going while the page was away
    assert back > before
    grows(page)
    click(page, "train_pause")
    _paused(page)
    assert_no_exception(page)
    click(page, "train_reset")


def test_two_tabs_are_two_sessions(page, app_url):
    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    training(page)
    tab = page.context.new_page()
    tab.set_default_timeout(30_000)
    _open(tab, f"{app_url}/train?map=paper-10x10&budget=200000000&seeds=1&v={LINK_VERSION}")
    # the second tab does not see the first tab's run
    tab.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
    assert samples(tab) == -1
    click(tab, "train_start")
    training(tab)
    poll(lambda: "2 trainings taking turns" in progress_label(tab), 30, "both tabs' trainings to take turns")
    click(page, "train_pause")  # pausing one tab leaves the other running
    _paused(page)
    grows(tab)
    _alone(tab)
    click(tab, "train_reset")
    tab.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
    assert samples(page) > 0, "resetting one tab touched the other"
    assert_no_exception(page)
    assert_no_exception(tab)
    tab.close()
    click(page, "train_reset")


def test_a_browser_closed_mid_run_stops_its_training(browser, page, app_url):
    gone = browser.new_context(viewport={"width": 1400, "height": 1000})
    other = gone.new_page()
    other.set_default_timeout(30_000)
    _open(other, f"{app_url}/train?{SMALL}")
    click(other, "train_start")
    training(other)
    _open(page, f"{app_url}/train?{SMALL}")
    click(page, "train_start")
    training(page)
    poll(lambda: "2 trainings taking turns" in progress_label(page), 30, "the two trainings to take turns")
    gone.close()  # no Pause, no Reset: the tab is simply gone
    _alone(page, timeout=45)  # its worker stops once the session has been gone for 10 s
    click(page, "train_pause")
    _paused(page)
    click(page, "train_reset")


def _download(page, key: str) -> str:
    """The file behind download button (or link) `key` of a paused page, once the page's run after Pause has
    ended (the config goes with the page; the results come from the server's download route)."""
    wait_idle(page, timeout=60)
    with page.expect_download(timeout=60_000) as dl:
        click(page, key)
    return dl.value.path().read_text()


def _rows(text: str) -> list[dict]:
    """The CSV's rows without the wall-clock column (the only one that depends on the machine)."""
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(io.StringIO(text))]


def test_two_sessions_train_different_experiments_at_once_in_isolation(browser, page, app_url, artifacts):
    a_cfg = TrainConfig(map="paper-6x6", method="mac", t_max=8, lr_actor=0.01, seeds=(0, 1), budget=200_000_000)
    b_cfg = TrainConfig(map="two-rooms", method="vanilla", lr_critic=0.02, seeds=(0,), budget=200_000_000)
    other = browser.new_context(viewport={"width": 1400, "height": 1000}).new_page()
    other.set_default_timeout(30_000)
    pages = {"a": page, "b": other}
    for key, cfg in (("a", a_cfg), ("b", b_cfg)):
        query = urllib.parse.urlencode(config_to_query(cfg, PRESETS[cfg.map]))
        _open(pages[key], f"{app_url}/train?{query}")
    for pg in pages.values():
        click(pg, "train_start")
    # both train at the same time (their labels say they take turns), each on its own grid
    poll(
        lambda: any("2 trainings taking turns" in progress_label(pg) for pg in pages.values()),
        60,
        "both sessions to train at once",
    )
    for key, name in (("a", "paper-6x6"), ("b", "two-rooms")):
        assert name in pages[key].locator('[data-testid="stCaptionContainer"]', has_text=GRID_LINE).first.inner_text()
    # a few records each (one every 400,000 samples per run), then Pause
    for pg in pages.values():
        poll(lambda pg=pg: samples(pg) >= 1_200_000, 120, "1,200,000 samples per run")
    for key, pg in pages.items():
        click(pg, "train_pause")
        _paused(pg)
        assert_no_exception(pg)
        pg.screenshot(path=str(artifacts / f"isolation-{key}.png"))
    for key, cfg in (("a", a_cfg), ("b", b_cfg)):
        # what the session ran: this experiment, on this grid
        ran = TrainConfig.from_json(_download(pages[key], "dl_config"))
        assert ran.grid_spec() == cfg.grid_spec() and ran.replace(map=cfg.map) == cfg
        rows = _rows(_download(pages[key], "dl_csv"))
        assert {r["method"] for r in rows} == set(cfg.methods)
        assert {int(r["seed"]) for r in rows} == set(cfg.seeds)
        assert len(rows) >= 4 * len(cfg.seeds)
        # the same experiment alone, headless, past the last recorded point: the same numbers, point for point
        # (records fall at fixed sample counts, and how a run is chunked never changes what it does). Pause
        # stops each run where it is, so the runs of one session can end at different points: each run is
        # compared up to its own last record.
        solo = Trainer(ran)
        solo.advance(max(int(r["samples"]) for r in rows))
        last = {}
        for r in rows:
            last[r["method"], r["seed"]] = max(last.get((r["method"], r["seed"]), 0), int(r["samples"]))
        solo_rows = [
            r for r in _rows(solo.results().csv_text()) if int(r["samples"]) <= last.get((r["method"], r["seed"]), -1)
        ]
        assert rows == solo_rows, f"session {key}'s numbers differ from a solo run"
    other.context.close()
