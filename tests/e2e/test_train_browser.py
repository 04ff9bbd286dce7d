"""The Train & compare page in a real browser: Train, Pause, Step and Reset drive a live training; the
grid from the builder and the config from the URL reach the page; a bad link warns instead of crashing.

Everything is polled with generous timeouts (the machine may be slow and shared); nothing asserts on timing.
"""

from __future__ import annotations

import time

import pytest
from st_browser import (
    PROGRESS_NUMBER,
    assert_no_exception,
    button,
    goto_page,
    paint_cell,
    poll,
    samples,
    screenshot,
    steady,
    wait_idle,
)

from mac_core.serving.links import LINK_VERSION

pytestmark = pytest.mark.browser

# A small experiment (6×6, both methods, 2 seeds = 4 runs), with a budget large enough that the training
# is still going when we pause it even on a fast machine (it runs at several million samples/s in total).
SMALL = f"map=paper-6x6&t_max=8&budget=200000000&seeds=2&v={LINK_VERSION}"
CHART_LINES = ".st-key-chart_J path.js-line"
# whether the page holds the Train page's style that hides Streamlit's status widget (ui.style.QUIET_STATUS)
QUIET_STATUS_ON = (
    """() => [...document.querySelectorAll('style')].some(s => s.textContent.includes('stStatusWidget'))"""
)


def _chart_signature(page) -> str:
    """What the main chart draws: the SVG paths of its lines and its x-axis range."""
    paths = page.locator(CHART_LINES).evaluate_all("els => els.map(e => e.getAttribute('d')).join('|')")
    xrange = page.locator(".st-key-chart_J .js-plotly-plot").first.evaluate(
        "gd => JSON.stringify(gd._fullLayout && gd._fullLayout.xaxis.range)"
    )
    return f"{xrange}#{paths}"


def test_train_pause_step_reset(page, app_url, artifacts):
    page.goto(f"{app_url}/train?{SMALL}")
    wait_idle(page, timeout=60)
    page.locator("h1", has_text="Train & compare").wait_for()
    assert "paper-6x6" in page.locator('[data-testid="stCaptionContainer"]').first.inner_text()
    assert "Press Train" in page.locator('[data-testid="stAlertContentInfo"]').first.inner_text()
    assert_no_exception(page)

    # Train: the number appears and grows, the chart redraws
    button(page, "train_start").click()
    page.locator(PROGRESS_NUMBER).first.wait_for(timeout=60_000)  # the first Train may compile or load the kernels
    page.locator(CHART_LINES).first.wait_for(timeout=30_000)
    first = poll(lambda: samples(page) if samples(page) > 0 else None, 60, "samples to be processed")
    chart0 = _chart_signature(page)
    second = poll(lambda: (s := samples(page)) > first and s, 30, f"the progress number to grow past {first}")
    poll(lambda: _chart_signature(page) != chart0, 30, "the main chart to redraw")
    third = poll(lambda: (s := samples(page)) > second and s, 30, f"the progress number to grow past {second}")
    assert first < second < third
    assert "running" in page.locator(".st-key-progress .mac-lab-progress").inner_text()
    assert page.evaluate(QUIET_STATUS_ON), "while training, Streamlit's status widget should be hidden"
    screenshot(page, artifacts / "train-running.png")

    # Pause: the number stops
    button(page, "train_pause").click()
    wait_idle(page, timeout=30)
    paused = steady(page)
    assert paused >= third
    time.sleep(1.0)
    assert samples(page) == paused, "the progress number changed after Pause"
    assert "paused" in page.locator(".st-key-progress .mac-lab-progress").inner_text()
    assert not page.evaluate(QUIET_STATUS_ON), "paused, Streamlit's status widget should show again"
    assert_no_exception(page)

    # Step: one iteration of each of the 4 runs adds a handful of samples (each rollout ≤ a few × T_max)
    button(page, "train_step").click()
    poll(lambda: samples(page) != paused, 30, "Step to change the progress number")
    wait_idle(page)
    stepped = steady(page, quiet=1.0)
    assert 0 < stepped - paused <= 1_000, (paused, stepped)
    assert_no_exception(page)
    page.screenshot(path=str(artifacts / "train-paused-stepped.png"))

    # Reset: the runs are dropped, the page asks for Train again
    button(page, "train_reset").click()
    wait_idle(page)
    poll(lambda: page.locator(PROGRESS_NUMBER).count() == 0, 30, "the progress metrics to disappear after Reset")
    info = page.locator('[data-testid="stAlertContentInfo"]', has_text="Press Train").first
    info.wait_for(timeout=30_000)
    assert_no_exception(page)
    page.screenshot(path=str(artifacts / "train-reset.png"))


def test_painted_grid_reaches_the_train_page(page, app_url, artifacts):
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Grid builder")
    page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for()
    paint_cell(page, 3, 4)

    goto_page(page, "Train & compare")
    page.locator("h1", has_text="Train & compare").wait_for()
    wait_idle(page)
    caption = page.locator('[data-testid="stCaptionContainer"]', has_text="Grid:").first.inner_text()
    assert "custom" in caption and "10×10" in caption, caption
    # the custom grid is in the URL, so a link reopens it
    assert "map=" in page.url and "paper-10x10" not in page.url, page.url
    assert_no_exception(page)
    page.screenshot(path=str(artifacts / "train-custom-grid.png"))


def test_bad_link_warns_and_falls_back_to_defaults(page, app_url, artifacts):
    page.goto(f"{app_url}/train?t_max=7&colour=red")
    wait_idle(page, timeout=60)
    page.locator("h1", has_text="Train & compare").wait_for()
    warning = page.locator('[data-testid="stAlertContentWarning"]', has_text="could not be used").first
    warning.wait_for(timeout=30_000)
    text = warning.inner_text()
    assert "t_max (T_max): must be a power of two" in text and "the default 16 is used" in text, text
    assert "ignored 'colour'" in text, text
    assert page.locator('[data-testid="stException"]').count() == 0
    assert_no_exception(page)
    caption = page.locator('[data-testid="stCaptionContainer"]', has_text="Grid:").first.inner_text()
    assert "paper-10x10" in caption, caption
    page.screenshot(path=str(artifacts / "train-bad-link.png"))
