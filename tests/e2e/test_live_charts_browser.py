"""The Train page's live charts in a real browser while a training runs: each chart is updated in place (the same
plot node takes every new figure: no chart is built afresh per redraw), never left hidden, and still shows what
it showed (titles, axis labels, legends, log axes, MAC and vanilla in their colours); in projector mode at
1280×720 the same charts are larger and Okabe–Ito coloured. Screenshots: artifacts/live-charts-*.png."""

from __future__ import annotations

import re
import time

import pytest
from st_browser import (
    assert_no_exception,
    click,
    poll,
    progress_label,
    record_errors,
    screenshot,
    training,
    wait_idle,
)

from mac_core.presentation.figures import COLORS, OKABE_ITO, PROJECTOR_SCALE
from mac_core.serving.links import LINK_VERSION

pytestmark = pytest.mark.browser

LIVE = f"map=paper-6x6&t_max=8&budget=20000000&seeds=2&record_points=2000&v={LINK_VERSION}"
"""4 runs on 6×6 recording every 10,000 samples: the charts' data moves at every redraw for longer than a test."""
CHARTS = ("chart_J", "chart_metrics", "chart_rollouts", "grid_mac", "grid_vanilla")

HIDDEN = """() => [...document.querySelectorAll('.st-key-chart_J .js-plotly-plot, [class*="st-key-grid_"] .js-plotly-plot')]
    .filter(g => getComputedStyle(g).visibility === 'hidden').length"""
SHOWN = "() => document.querySelectorAll('.st-key-chart_J .js-plotly-plot').length"

MARK = """(keys) => keys.map(k => { const g = document.querySelector(`.st-key-${k} .js-plotly-plot`);
    if (!g) return false; g.__macLabMark = k; return true; })"""
"""Tag each chart's plot node: a node built afresh would not carry the tag."""
STATE = """(keys) => Object.fromEntries(keys.map(k => { const g = document.querySelector(`.st-key-${k} .js-plotly-plot`);
    return [k, g ? {marked: g.__macLabMark === k, redraws: +(g.dataset.redraws || 0),
                    lines: [...g.querySelectorAll('path.js-line')].map(p => (p.getAttribute('d') || '').length).join(',')}
                 : null]; }))"""
TEXTS = """(key) => { const g = document.querySelector(`.st-key-${key} .js-plotly-plot`);
    const all = (sel) => [...g.querySelectorAll(sel)].map(e => e.textContent);
    return {title: all('.gtitle'), x: all('.xtitle, [class*="x"][class$="title"]'), y: all('.ytitle, [class*="y"][class$="title"]'),
            legend: all('.legendtext'), strokes: [...g.querySelectorAll('path.js-line')].filter(p => parseFloat(p.style.strokeWidth) > 0)
                .map(p => p.style.stroke),
            xfont: parseFloat((g.querySelector('.xtitle') || {style: {}}).style.fontSize || 0),
            ylog: !!(g._fullLayout && g._fullLayout.yaxis && g._fullLayout.yaxis.type === 'log'),
            logs: Object.keys(g._fullLayout || {}).filter(k => /^yaxis/.test(k) && g._fullLayout[k].type === 'log')}; }"""


def _rgb(hex_color: str) -> str:
    h = hex_color.lstrip("#")
    return "rgb({}, {}, {})".format(*(int(h[i : i + 2], 16) for i in (0, 2, 4)))


def _start(page, app_url, query=LIVE):
    page.goto(f"{app_url}/train?{query}")
    wait_idle(page, timeout=90)
    click(page, "train_start")
    training(page, timeout=90)
    for key in CHARTS:
        page.locator(f".st-key-{key} .js-plotly-plot path").first.wait_for(state="attached", timeout=90_000)


def test_live_charts_are_updated_in_place_while_training(page, app_url, artifacts):
    errors = record_errors(page)
    _start(page, app_url)
    assert all(page.evaluate(MARK, list(CHARTS)))
    before = page.evaluate(STATE, list(CHARTS))
    hidden, seen = 0, 0
    # 12 s: the main chart redraws about twice a second, the panels every 5 s, the grids every 10 s
    # (ui/live_feed.py)
    for _ in range(48):
        hidden += page.evaluate(HIDDEN)
        seen += page.evaluate(SHOWN)
        time.sleep(0.25)
    after = page.evaluate(STATE, list(CHARTS))
    screenshot(page, artifacts / "live-charts-training.png")
    click(page, "train_pause")
    assert seen > 0
    assert hidden == 0, f"a live chart was hidden in {hidden} checks"
    for key in CHARTS:
        assert after[key] is not None, f"{key} is gone"
        assert after[key]["marked"], f"{key} was built afresh (a new plot node) instead of updated in place"
    # the charts did take new data meanwhile: the main chart several times, its lines longer
    assert after["chart_J"]["redraws"] >= before["chart_J"]["redraws"] + 4, (before["chart_J"], after["chart_J"])
    assert after["chart_J"]["lines"] != before["chart_J"]["lines"]
    assert after["chart_metrics"]["redraws"] > before["chart_metrics"]["redraws"]
    assert after["grid_mac"]["redraws"] > before["grid_mac"]["redraws"]

    # what the charts show: titles, axis labels, legends, log axes, the methods' colours
    j = page.evaluate(TEXTS, "chart_J")
    assert any("Average reward" in t for t in j["title"]), j["title"]
    assert "samples per run" in j["x"] and "average reward" in j["y"], (j["x"], j["y"])
    assert any(t.startswith("MAC") for t in j["legend"]) and any(t.startswith("Vanilla") for t in j["legend"])
    assert {_rgb(COLORS["mac"]), _rgb(COLORS["vanilla"])} <= set(j["strokes"]), j["strokes"]
    panel = page.evaluate(TEXTS, "chart_metrics")
    assert len(panel["logs"]) >= 2, panel["logs"]  # ‖∇J‖ and τ_mix on log axes
    assert "‖∇J‖" in panel["y"], panel["y"]
    grid = page.evaluate(TEXTS, "grid_mac")
    assert any("policy" in t for t in grid["title"]), grid["title"]
    # hover comes back once paused, when the pointer enters the chart (while training the charts are static)
    poll(lambda: re.search("paused|finished", progress_label(page)), 60, "the label to say paused")
    wait_idle(page)
    assert page.locator(".st-key-chart_J .js-plotly-plot .nsewdrag").count() == 0  # no fresh plot at the Pause
    page.locator(".st-key-chart_J .mac-lab-live-chart").hover()
    page.locator(".st-key-chart_J .js-plotly-plot .nsewdrag").first.wait_for(state="attached", timeout=30_000)
    still = page.evaluate(STATE, ["chart_J"])
    assert still["chart_J"]["marked"], "pausing built the main chart afresh"
    assert_no_exception(page)
    assert not [e for e in errors if "live" in e or "plotly" in e.lower() or "pageerror" in e], errors


def test_live_charts_in_projector_mode_at_1280x720(browser, app_url, artifacts):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, device_scale_factor=1)
    try:
        page = context.new_page()
        page.set_default_timeout(60_000)
        errors = record_errors(page)
        normal = {}
        for mode in ("normal", "projector"):
            query = LIVE + ("&projector=1" if mode == "projector" else "")
            _start(page, app_url, query)
            time.sleep(2.5)
            normal[mode] = page.evaluate(TEXTS, "chart_J")
            page.screenshot(path=str(artifacts / f"live-charts-{mode}-1280x720.png"))
            screenshot(page, artifacts / f"live-charts-{mode}-full.png", width=1280)
            click(page, "train_reset")
            wait_idle(page, timeout=60)
        plain, big = normal["normal"], normal["projector"]
        assert "samples per run" in big["x"] and any(t.startswith("MAC") for t in big["legend"]), big
        assert big["xfont"] >= 1.4 * plain["xfont"] > 0, (plain["xfont"], big["xfont"], PROJECTOR_SCALE)
        okabe = {_rgb(c) for c in OKABE_ITO}
        assert big["strokes"] and set(big["strokes"]) <= okabe, big["strokes"]
        assert_no_exception(page)
        assert not [e for e in errors if "pageerror" in e], errors
    finally:
        context.close()
