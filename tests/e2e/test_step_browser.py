"""The Step box in a real browser: Step shows what the iteration did, in Algorithm 1's lines, with its maths
typeset, both methods in tabs, the rollout drawn on the grid, and the box goes when the run moves on."""

from __future__ import annotations

import pytest
from st_browser import assert_no_exception, button, poll, screenshot, wait_idle

from mac_core.serving.links import LINK_VERSION

pytestmark = pytest.mark.browser

SMALL = f"map=paper-6x6&t_max=8&budget=200000000&seeds=2&v={LINK_VERSION}"
BOX = ".st-key-step_trace"


def test_step_explains_itself(page, app_url, artifacts):
    page.goto(f"{app_url}/train?{SMALL}")
    wait_idle(page, timeout=60)
    page.locator("h1", has_text="Train & compare").wait_for()
    assert page.locator(BOX).count() == 0
    for _ in range(3):
        button(page, "train_step").click()
        wait_idle(page, timeout=120)
    box = page.locator(BOX)
    box.wait_for(timeout=60_000)
    assert_no_exception(page)
    text = box.inner_text()
    assert "What this Step did: iteration t = 2 of Algorithm 1" in text
    for line in (
        "Line 3 — level.",
        "Line 4 — start.",
        "Lines 5–7 — rollout.",
        "Line 9 — estimates",
        "Line 10 — updates",
    ):
        assert line in text, line
    # the maths is typeset (KaTeX), not left as raw TeX
    assert box.locator(".katex").count() > 20
    assert "\\eta_{t+1}" not in text and "$j_t" not in text
    # both methods, each with its rollout drawn on the grid (a path trace of the policy figure)
    tabs = box.locator('[role="tab"]')
    assert [tabs.nth(i).inner_text() for i in range(tabs.count())] == ["MAC, seed 0", "Vanilla AC, seed 0"]
    chart = box.locator(".mac-lab-live-chart.js-plotly-plot").first
    chart.wait_for(timeout=30_000)
    names = chart.evaluate("gd => gd.data.map(d => d.name || '')")
    assert any(n.startswith("this rollout") for n in names), names
    screenshot(page, artifacts / "step-box.png")
    tabs.nth(1).click()
    poll(lambda: "Vanilla AC rolls out a fixed" in box.inner_text(), 30, "the vanilla tab to show")
    box.scroll_into_view_if_needed()
    page.screenshot(path=str(artifacts / "step-box-vanilla.png"))
    # Reset drops the runs, and the box with them
    button(page, "train_reset").click()
    wait_idle(page, timeout=60)
    poll(lambda: page.locator(BOX).count() == 0, 30, "the Step box to go after Reset")
