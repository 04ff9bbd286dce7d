"""The protocol-level student (protocol.Student) checked against a real Chromium page on the same server: one
after the other, each opens the Train page, presses Train, is watched, presses Pause. They must send the same
widget states with the click (a rerun of the buttons' fragment), be sent the same fragment timers, poll the page's live feed about as often, and see
the same readout: a number that grows while training and stops at "paused"."""

from __future__ import annotations

import asyncio
import os
import shutil
import time

import pytest
from harness import QUERY, click_at, in_thread, launch, poll, serve
from protocol import Student, number
from protocol import run as run_async
from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg

pytestmark = [pytest.mark.browser, pytest.mark.load]
WATCH = 6.0


def _browser_session(url: str) -> dict:
    """What a Chromium page sends and is sent over its websocket (decoded), and its readout."""
    from playwright.sync_api import sync_playwright

    frames: list[tuple[str, float, bytes]] = []
    feed: list[float] = []  # when the page asked its live feed

    def on_ws(ws):
        ws.on("framesent", lambda p: frames.append(("sent", time.monotonic(), p)))
        ws.on("framereceived", lambda p: frames.append(("recv", time.monotonic(), p)))

    with sync_playwright() as pw:
        browser = launch(pw)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.on("websocket", on_ws)
            page.on("request", lambda r: feed.append(time.monotonic()) if "/live-feed" in r.url else None)
            page.goto(f"{url}/train?{QUERY}")
            page.locator(".st-key-train_start button").first.wait_for()
            page.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
            click_at(page, ".st-key-train_start button")
            number_el = page.locator(".st-key-progress .mac-lab-metric-value").first
            poll(lambda: number(number_el.inner_text()) or 0, 120, "the page to train")
            seen, t_end = [], time.monotonic() + WATCH
            while time.monotonic() < t_end:  # Playwright delivers the frames while it is called
                seen.append(number(number_el.inner_text()))
                page.wait_for_timeout(50)
            click_at(page, ".st-key-train_pause button")
            label = page.locator(".st-key-progress .mac-lab-progress").first
            poll(lambda: "paused" in label.inner_text(), 60, "the page to pause")
            page.wait_for_timeout(1500)
            after = number(number_el.inner_text())
            page.wait_for_timeout(1500)
            return {
                "frames": frames, "feed": feed, "numbers": seen, "stopped": after == number(number_el.inner_text())
            }  # fmt: skip
        finally:
            browser.close()


async def _student_session(url: str) -> dict:
    s = await Student(url, query=QUERY).start()
    await s.wait_for_button("train_start")
    while not s.finished.is_set():
        await asyncio.sleep(0.05)
    t_train = await s.click("train_start")
    while not any(n > 0 for _, n in s.numbers):
        assert time.monotonic() - t_train < 120, "the student's Train took no effect"
        await asyncio.sleep(0.05)
    t_watch = time.monotonic()
    await asyncio.sleep(WATCH)
    t_pause = await s.click("train_pause")
    while not any("paused" in lb for t, lb in s.labels if t >= t_pause):
        assert time.monotonic() - t_pause < 60, "the student's Pause took no effect"
        await asyncio.sleep(0.05)
    await asyncio.sleep(1.5)
    after = s.last_number()
    await asyncio.sleep(1.5)
    await s.close()
    return {"student": s, "t_watch": t_watch, "t_pause": t_pause, "stopped": after == s.last_number()}


def _states(msg: BackMsg) -> set[bytes]:
    return {w.SerializeToString(deterministic=True) for w in msg.rerun_script.widget_states.widgets}


def test_the_protocol_student_behaves_as_a_chromium_page():
    pytest.importorskip("playwright")
    if shutil.which("chromium") is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("the browser check is required in CI: chromium is not on PATH")
        pytest.skip("chromium is not on PATH (apt-get install -y chromium)")
    with serve(log_name="load-check-streamlit.log") as (url, _proc):
        b = in_thread(lambda: _browser_session(url))
        st = run_async(_student_session(url))
    s = st["student"]

    sent, recv = [], []
    for kind, t, payload in b["frames"]:
        data = payload if isinstance(payload, bytes) else payload.encode("latin1")
        (sent if kind == "sent" else recv).append((t, data))
    b_sent = [BackMsg.FromString(d) for _, d in sent]
    b_recv = [ForwardMsg.FromString(d) for _, d in recv]

    # the Train click: the same widget states, the same trigger
    def train_click(msgs):
        return next(
            m
            for m in msgs
            if any(w.trigger_value and w.id.endswith("-train_start") for w in m.rerun_script.widget_states.widgets)
        )

    s_train = train_click([m for _, m in s.sent])
    assert _states(train_click(b_sent)) == _states(s_train)
    # a rerun of the fragment that drew the button (the buttons' column), not of the whole page
    assert train_click(b_sent).rerun_script.fragment_id == s_train.rerun_script.fragment_id != ""
    assert not s_train.rerun_script.is_auto_rerun
    # the same page, query string and fragment timers
    assert {m.rerun_script.page_script_hash for m in b_sent[1:]} == {
        m.rerun_script.page_script_hash for _, m in s.sent[1:]
    }
    b_timers = {
        (m.auto_rerun.fragment_id, m.auto_rerun.interval) for m in b_recv if m.WhichOneof("type") == "auto_rerun"
    }
    s_timers = {(f, i) for _, f, i in s.auto_rerun_log}
    # the same timers
    assert sorted(i for _, i in b_timers) == sorted(i for _, i in s_timers)
    assert b_timers & s_timers, (b_timers, s_timers)
    # the live feed, asked at the period it answers (0.2 s alone): the student as the readout's script says, the
    # page never more often (a busy Chromium's timers fire late), and not a fraction as often
    asked = 1.0 / 0.2
    s_polls = [t for t, _ in s.polls if st["t_watch"] <= t <= st["t_pause"]]
    s_rate = (len(s_polls) - 1) / (s_polls[-1] - s_polls[0])
    b_polls = b["feed"][len(b["feed"]) // 4 :]  # (from a while after the Train click)
    b_rate = (len(b_polls) - 1) / (b_polls[-1] - b_polls[0])
    assert 0.8 * asked <= s_rate <= 1.1 * asked, s_rate
    assert 0.25 * asked <= b_rate <= 1.1 * asked, b_rate
    # the readout: a number that grows, changing about as often for both
    assert len({n for _, n in s.numbers}) >= 5 and len({x for x in b["numbers"] if x}) >= 5
    grow = [n for t, n in s.numbers if st["t_watch"] <= t <= st["t_pause"]]
    assert grow == sorted(grow) and len(set(grow)) >= 0.4 * len(set(x for x in b["numbers"] if x)), (grow, b["numbers"])
    assert {k for _, k in s.figures} >= {"chart_J"}, "the feed sent the student no main chart"
    assert b["stopped"] and st["stopped"], "the number moved after Pause"
    assert "paused" in s.labels[-1][1]
