"""In a real browser at 1280×720 (a projector's resolution): projector mode from the link makes the type ≥ 1.5×
larger on every page and survives navigation; no Deploy button (the hosting defaults); from opening the app
to the live verdict; the downloaded report opens offline with the verdict and the config.

Screenshots go to artifacts/ (projector-*.png, verdict-live.png)."""

from __future__ import annotations

import re
import time

import pytest
from st_browser import assert_no_exception, goto_page, wait_idle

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
        """() => parseFloat(getComputedStyle(document.querySelector('[data-testid="stMarkdownContainer"] p')).fontSize)"""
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
    for title, name in (("Train & compare", "train"), ("Mixing explorer", "mixing"), ("Grid builder", "builder")):
        goto_page(page, title)
        _wait_for_style(page, True)
        assert "projector=1" in page.url, page.url  # kept in the link, also where the page rewrites it
        assert_no_exception(page)
        if name != "train":
            page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for(timeout=60_000)
            time.sleep(1.0)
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
    page.locator('.st-key-progress [data-testid="stProgress"]', has_text="finished").wait_for(timeout=120_000)
    wait_idle(page, timeout=60)
    text = verdict.first.inner_text()
    # at the budget: an iteration is atomic, so a run may end up to T_max - 1 = 7 samples past it
    at_budget = r"Verdict at 400,00[0-7] samples per run"
    assert re.search(at_budget, text) and "3 seeds" in text, text
    assert page.locator(".st-key-train_start button").first.inner_text().strip() == "Train a fresh run"

    with page.expect_download(timeout=120_000) as dl:
        page.locator(".st-key-download_report button").first.click()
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
