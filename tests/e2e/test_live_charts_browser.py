"""While training, the live charts are never left hidden. Streamlit 1.68 remounts a plotly chart whose figure
changed and keeps the fresh one `visibility: hidden` until it has measured its container; on a busy browser
that leaves the main J chart and the grids hidden in many polls, or for good. ui/style.py shows them at once;
this polls the real page while it trains."""

from __future__ import annotations

import time

import pytest
from st_browser import wait_idle

pytestmark = pytest.mark.browser

HIDDEN = """() => [...document.querySelectorAll('.st-key-chart_J .js-plotly-plot, [class*="st-key-grid_"] .js-plotly-plot')]
    .filter(g => getComputedStyle(g).visibility === 'hidden').length"""
SHOWN = "() => document.querySelectorAll('.st-key-chart_J .js-plotly-plot').length"


def test_live_charts_are_never_hidden_while_training(page, app_url):
    page.goto(f"{app_url}/train?map=paper-6x6&t_max=8&budget=200000000&seeds=2")
    wait_idle(page, timeout=90)
    page.locator(".st-key-train_start button").first.click()
    page.locator(".st-key-chart_J .js-plotly-plot").first.wait_for(state="attached", timeout=90_000)
    hidden, seen = 0, 0
    for _ in range(24):
        hidden += page.evaluate(HIDDEN)
        seen += page.evaluate(SHOWN)
        time.sleep(0.25)
    page.locator(".st-key-train_pause button").first.click(no_wait_after=True)
    assert seen > 0
    assert hidden == 0, f"a live chart was hidden in {hidden} checks"
