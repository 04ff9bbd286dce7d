"""In a real browser at 1280×720 (a projector's resolution): projector mode from the link makes the type ≥ 1.5×
larger on every page and survives navigation; no Deploy button (the hosting defaults); from opening the app
to the live verdict; the downloaded report opens offline with the verdict and the config.

At 1280×720 and 1280×800, with a lesson followed on Train & compare: S and G in two Okabe–Ito colours with their
letters on every view of the learners' grids (read from the charts' plotly data); no button, label, metric label
or page link whose text is wider than its box; the lesson's guide and the main chart both on the screen; the
metrics panel's subplot titles apart from each other and from the axes' labels, in projector mode and without
it; a brush's error on the Grid builder leaves the grid where it was.

Screenshots go to artifacts/ (projector-*.png, normal-panels-*.png, builder-message-*.png, verdict-live.png)."""

from __future__ import annotations

import re
import time

import pytest
from st_browser import assert_no_exception, canvas_cell_xy, click, goto_page, poll, wait_idle

from mac_core.presentation.figures import OKABE_ITO
from mac_core.serving.links import LINK_VERSION

pytestmark = pytest.mark.browser

SMALL = f"map=paper-6x6&t_max=8&budget=400000&seeds=3&v={LINK_VERSION}"


@pytest.fixture
def small_page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, device_scale_factor=1, accept_downloads=True)
    pg = context.new_page()
    pg.set_default_timeout(60_000)
    yield pg
    context.close()


def _paragraph_px(page) -> float:
    return page.evaluate(
        """() => parseFloat(getComputedStyle(document.querySelector('[data-testid="stMain"] [data-testid="stMarkdownContainer"] p')).fontSize)"""
    )


def _wait_for_style(page, on: bool) -> None:
    page.wait_for_function(
        "(on) => (getComputedStyle(document.documentElement).fontSize === '24px') === on", arg=on, timeout=60_000
    )


def test_projector_mode_from_the_link_on_every_page(small_page, app_url, artifacts):
    page = small_page
    page.goto(app_url)
    wait_idle(page, timeout=90)
    _wait_for_style(page, False)
    normal = _paragraph_px(page)
    assert page.locator('[data-testid="stAppDeployButton"]').count() == 0  # toolbarMode = "viewer"
    assert page.locator(".st-key-projector input").first.is_checked() is False

    page.goto(f"{app_url}/?projector=1")
    wait_idle(page, timeout=90)
    _wait_for_style(page, True)
    assert _paragraph_px(page) >= 1.5 * normal
    assert page.locator(".st-key-projector input").first.is_checked()
    page.screenshot(path=str(artifacts / "projector-home.png"))
    assert page.evaluate(OVERFLOWING) == []
    pages = (("Train & compare", "train"), ("Mixing explorer", "mixing"), ("Grid builder", "builder"))
    more = (
        ("Lessons", "lessons"),
        ("MLMC estimator lab", "mlmc"),
        ("Findings", "findings"),
        ("Paper & theory", "theory"),
    )
    for title, name in pages + more:
        goto_page(page, title)
        _wait_for_style(page, True)
        assert "projector=1" in page.url, page.url  # kept in the link, also where the page rewrites it
        assert_no_exception(page)
        if name in ("mixing", "builder"):
            page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for(timeout=60_000)
            time.sleep(1.0)
        assert page.evaluate(OVERFLOWING) == [], name  # no label cut off, on any page
        page.screenshot(path=str(artifacts / f"projector-{name}.png"))

    # switching it off takes the style away and the parameter out of the link
    page.locator(".st-key-projector label").first.click()
    wait_idle(page, timeout=60)
    _wait_for_style(page, False)
    assert "projector" not in page.url


def test_from_opening_the_app_to_the_live_verdict_and_the_report(small_page, app_url, artifacts, tmp_path):
    page = small_page
    page.goto(app_url)  # as a new user: Home, then Train & compare on its defaults (10×10, 2 methods × 5 seeds)
    wait_idle(page, timeout=90)
    t0, clicks = time.monotonic(), 0
    page.locator('[data-testid="stSidebarNav"] a', has_text="Train & compare").first.click()
    clicks += 1
    page.locator(".st-key-train_start button").first.click()
    clicks += 1
    verdict = page.locator(".st-key-verdict")
    page.wait_for_function(
        """() => { const v = document.querySelector('.st-key-verdict');
                   return v && /Verdict at [1-9][0-9,]* samples per run/.test(v.innerText); }""",
        timeout=90_000,
    )
    seconds = time.monotonic() - t0
    text = verdict.first.inner_text()
    print(f"\nopening the app to the live verdict: {clicks} clicks, {seconds:.1f} s: {text.splitlines()[0]}")
    assert re.search(r"(MAC ahead|vanilla ahead|no clear difference)", text)
    assert "95% interval" in text and "5 seeds" in text
    page.screenshot(path=str(artifacts / "verdict-live.png"))

    # a short run (6×6, 3 seeds) finishes: the verdict stays, at the budget
    page.goto(f"{app_url}/train?{SMALL}")
    wait_idle(page, timeout=90)
    page.locator(".st-key-train_start button").first.click()
    page.locator(".st-key-progress .mac-lab-progress", has_text="finished").wait_for(timeout=120_000)
    wait_idle(page, timeout=60)
    text = verdict.first.inner_text()
    # at the budget: an iteration is atomic, so a run may end up to T_max - 1 = 7 samples past it
    at_budget = r"Verdict at 400,00[0-7] samples per run"
    assert re.search(at_budget, text) and "3 seeds" in text, text
    assert page.locator(".st-key-train_start button").first.inner_text().strip() == "Train a fresh run"

    with page.expect_download(timeout=120_000) as dl:
        page.locator(".st-key-download_report a").first.click()
    path = tmp_path / "report.html"
    dl.value.save_as(path)
    html = path.read_text(encoding="utf-8")
    assert re.search(at_budget, html) and "&quot;t_max&quot;: 8" in html
    assert "python -m mac_core train --map paper-6x6 --t-max 8" in html
    assert not re.search(r"<(script|link)\b[^>]*(src|href)\s*=\s*[\"']?(https?:)?//", html, flags=re.I)

    offline = page.context.browser.new_context(viewport={"width": 1280, "height": 720}, offline=True)
    try:
        rp = offline.new_page()
        rp.goto(path.as_uri())
        rp.locator(".js-plotly-plot path.js-line").first.wait_for(timeout=60_000)
        assert rp.locator(".js-plotly-plot").count() == 2
        rp.screenshot(path=str(artifacts / "report-offline.png"), full_page=True)
    finally:
        offline.close()


# -- a lecture hall's screens: 1280×720 and 1280×800 -------------------------------------------------------
SIZES = [(1280, 720), (1280, 800)]

OVERFLOWING = """() => [...document.querySelectorAll(
        'button, button *, a[data-testid^="stBaseLinkButton"], a[data-testid^="stBaseLinkButton"] *, label, label *, '
        + '[data-testid="stMetricLabel"], [data-testid="stMetricLabel"] *, '
        + '[data-testid="stSidebarNav"] a, [data-testid="stSidebarNav"] a *, [data-testid="stExpander"] summary *')]
    .filter(e => e.offsetParent !== null && e.innerText && e.innerText.trim() && e.scrollWidth > e.clientWidth + 1)
    .map(e => `${e.innerText.trim().slice(0, 40)} (${e.scrollWidth} px in ${e.clientWidth})`)"""
"""The labels whose text is wider than their box (cut off, usually with an ellipsis)."""

BOX = "(e) => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; }"

MARKS = """(key) => {
    const gd = document.querySelector(`.st-key-${key} .mac-lab-live-chart`);
    if (!gd || !gd.data) return null;
    const out = {};
    for (const t of gd.data) if (t.name === 'start (S)' || t.name === 'goal (G)')
        out[t.name] = {color: t.marker.color, text: [...t.text]};
    return out;
}"""
"""The S and G badges' colours and letters, read from a live chart's plotly data."""

PANEL_BOXES = """(key) => {
    const gd = document.querySelector(`.st-key-${key} .mac-lab-live-chart`);
    if (!gd) return null;
    const box = e => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
    const titles = [...gd.querySelectorAll('g.annotation')].map(box);
    const axes = [...gd.querySelectorAll('.g-xtitle text, .g-ytitle text, .xtick text, .ytick text, .legend')]
        .map(box).filter(b => b[2] > b[0]);
    return {titles, axes, chart: box(gd)};
}"""
"""The bounding boxes of a metrics panel's subplot titles, of its axis titles, tick labels and legend, and of
the chart."""


def _meets(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _inside(box, w: int, h: int) -> bool:
    """`box` on the w×h screen (to a pixel: scrolled into view, a box may end a fraction of one past the edge)."""
    return box[0] >= -1 and box[1] >= -1 and box[2] <= w + 1 and box[3] <= h + 1


def _sized_page(browser, w: int, h: int):
    context = browser.new_context(viewport={"width": w, "height": h}, device_scale_factor=1)
    pg = context.new_page()
    pg.set_default_timeout(60_000)
    return context, pg


def _open_lesson_step(page, app_url, projector: bool) -> None:
    """Lesson 3, step 2 (6×6, every rollout from S) set up on Train & compare and trained (a few seconds): every
    chart drawn (the verdict, the main chart, the panels, the grids, the downloads)."""
    from mac_core.presentation.lessons import CLAIM

    page.goto(f"{app_url}/lessons" + ("?projector=1" if projector else ""))
    wait_idle(page, timeout=90)
    page.locator('[data-testid="stSelectbox"]').first.click()
    page.get_by_role("option", name=CLAIM.title).click()
    wait_idle(page)
    click(page, "lesson_next")
    wait_idle(page)
    click(page, "lesson_run")
    wait_idle(page, timeout=90)
    assert page.locator("h1").first.inner_text().strip() == "Train & compare"
    click(page, "train_start")  # (a Step would open its explanation above the charts)
    page.locator(".st-key-progress .mac-lab-progress", has_text="finished").wait_for(timeout=300_000)
    for key in ("chart_J", "chart_metrics", "grid_mac", "grid_vanilla"):
        page.locator(f".st-key-{key} .mac-lab-live-chart .main-svg").first.wait_for(timeout=120_000)
    page.locator(".st-key-dl_csv a").first.wait_for(timeout=60_000)
    wait_idle(page, timeout=60)
    page.mouse.move(0, 0)  # no tooltip over the page
    time.sleep(1.0)


def _panel_titles_apart(page, key: str = "chart_metrics") -> None:
    boxes = poll(lambda: page.evaluate(PANEL_BOXES, key), 30, "the metrics panel")
    titles, axes, chart = boxes["titles"], boxes["axes"], boxes["chart"]
    assert len(titles) == 4, titles
    for i, a in enumerate(titles):
        assert a[0] >= chart[0] - 1 and a[2] <= chart[2] + 1, f"title {i} runs past the chart: {a} in {chart}"
        for b in titles[i + 1 :]:
            assert not _meets(a, b), f"subplot titles overlap: {a} and {b}"
        hits = [b for b in axes if _meets(a, b)]
        assert not hits, f"subplot title {i} {a} overlaps an axis's labels {hits}"


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_the_train_page_fits_a_projector(browser, app_url, artifacts, size):
    """Projector mode with a lesson followed: S and G in distinct palette colours with their letters on every
    learner's grid; no label cut off; the lesson's "what to watch" and the main chart on one screen; the metrics
    panel's titles apart."""
    w, h = size
    context, page = _sized_page(browser, w, h)
    try:
        _open_lesson_step(page, app_url, projector=True)
        _wait_for_style(page, True)
        page.screenshot(path=str(artifacts / f"projector-train-{w}x{h}.png"))

        # the main chart starts well above the bottom edge; scrolled to, it is whole beside the lesson's guide
        guide = page.locator(".st-key-lesson_guide").first
        chart = page.locator(".st-key-chart_J").first
        assert "What to watch." in guide.inner_text()
        top = chart.evaluate(BOX)[1]
        assert top <= h - 200, f"the main chart starts at {top:.0f} px of {h}"
        chart.evaluate("e => e.scrollIntoView({block: 'end'})")
        time.sleep(0.5)
        g, c = guide.evaluate(BOX), chart.evaluate(BOX)
        assert _inside(g, w, h), f"the lesson's guide {g} is not on the {w}×{h} screen"
        assert _inside(c, w, h), f"the main chart {c} is not on the {w}×{h} screen"
        assert c[3] - c[1] > 0.45 * h  # a chart, not a sliver
        page.screenshot(path=str(artifacts / f"projector-train-{w}x{h}-chart.png"))

        assert page.evaluate(OVERFLOWING) == []
        _panel_titles_apart(page)

        # every view of the learners' grids: S and G in two Okabe–Ito colours, each with its letter
        for view in ("policy", "critic value", "visits"):
            page.locator(".st-key-grid_view button", has_text=view).first.click()
            wait_idle(page)
            for key in ("grid_mac", "grid_vanilla"):
                marks = poll(lambda key=key: page.evaluate(MARKS, key), 30, f"the S and G badges of {key}")
                s, g = marks["start (S)"], marks["goal (G)"]
                assert s["color"] != g["color"] and {s["color"], g["color"]} <= set(OKABE_ITO), (view, marks)
                assert s["text"] == ["<b>S</b>"] and g["text"] == ["<b>G</b>"], (view, marks)
        page.locator(".st-key-grid_mac").first.evaluate("e => e.scrollIntoView({block: 'start'})")
        time.sleep(0.5)
        page.screenshot(path=str(artifacts / f"projector-grids-{w}x{h}.png"))

        # a finished run: its longest labels ("Train a fresh run", the downloads, the report) fit too
        page.goto(f"{app_url}/train?projector=1&map=paper-6x6&t_max=8&budget=1000&seeds=1&v={LINK_VERSION}")
        wait_idle(page, timeout=90)
        click(page, "train_start")
        page.locator(".st-key-progress .mac-lab-progress", has_text="finished").wait_for(timeout=120_000)
        page.locator(".st-key-download_report a").first.wait_for(timeout=120_000)
        wait_idle(page, timeout=60)
        assert page.evaluate(OVERFLOWING) == []
        assert page.locator(".st-key-train_start button").first.inner_text().strip() == "Train a fresh run"
    finally:
        context.close()


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_normal_mode_panel_titles_and_labels_fit(browser, app_url, artifacts, size):
    """The 2×2 metrics panel at 1280 px without projector mode: its subplot titles are apart; no label is cut off."""
    w, h = size
    context, page = _sized_page(browser, w, h)
    try:
        _open_lesson_step(page, app_url, projector=False)
        _panel_titles_apart(page)
        assert page.evaluate(OVERFLOWING) == []
        page.locator(".st-key-chart_metrics").first.evaluate("e => e.scrollIntoView({block: 'start'})")
        time.sleep(0.5)
        page.screenshot(path=str(artifacts / f"normal-panels-{w}x{h}.png"))
    finally:
        context.close()


@pytest.mark.parametrize("projector", [True, False], ids=["projector", "normal"])
@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_a_builder_message_does_not_move_the_grid(browser, app_url, artifacts, size, projector):
    """A brush's error (a wall on the only start) appears above the grid without moving it: a click placed
    before the message paints the cell it was aimed at."""
    w, h = size
    context, page = _sized_page(browser, w, h)
    try:
        page.goto(f"{app_url}/grid_builder" + ("?projector=1" if projector else ""))
        wait_idle(page, timeout=90)
        page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for()
        # no scroll anchoring (Chromium's would hide a shift of the page below the viewport's top)
        page.add_style_tag(content="* { overflow-anchor: none !important; }")
        grid = page.locator(".st-key-grid_canvas").first
        grid.evaluate("e => e.scrollIntoView({block: 'start'})")  # in projector mode it starts below the fold
        time.sleep(0.5)
        before = grid.evaluate(BOX)
        aim = canvas_cell_xy(page, 1, 1)
        x, y = canvas_cell_xy(page, 0, 0)
        page.mouse.click(x, y)  # the default brush is a wall: on the only start, an error
        page.locator(".st-key-canvas_message [data-testid='stAlertContentError']", has_text="no start").wait_for()
        wait_idle(page)
        time.sleep(0.5)
        after = grid.evaluate(BOX)
        assert after == before, f"the grid moved from {before} to {after}"
        page.screenshot(path=str(artifacts / f"builder-message-{w}x{h}-{'projector' if projector else 'normal'}.png"))
        page.mouse.click(*aim)
        page.wait_for_function(
            "() => (document.querySelector('[data-testid=\"stTextArea\"] textarea').value.split('\\n')[1] || '')[1] === '#'",
            timeout=30_000,
        )
        assert page.evaluate(OVERFLOWING) == []
    finally:
        context.close()
