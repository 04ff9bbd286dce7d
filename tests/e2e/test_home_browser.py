"""Home's two experiments in a real browser: each button opens Train & compare on its config and the training
starts by itself; "See MAC win" reads "MAC ahead", with the why under the verdict. Nothing asserts on timing
(the time from the click to "MAC ahead" is printed)."""

from __future__ import annotations

import time
import urllib.parse

import pytest
from st_browser import assert_no_exception, button, poll, samples, screenshot, wait_idle

from mac_core.presentation import showcase
from mac_core.serving.links import config_to_query

pytestmark = pytest.mark.browser
SHOTS = "/tmp/why-shots"


def _query(page) -> dict[str, str]:
    return {k: v[0] for k, v in urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query).items()}


def _open_from_home(page, app_url, show) -> float:
    page.goto(app_url)
    wait_idle(page, timeout=60)
    page.locator(f".st-key-home_{show.key} button").first.wait_for()
    assert page.locator('[data-testid="stPageLink"] a[href*="findings"]').count() >= 1, "Home links Findings"
    clicked = time.monotonic()
    button(page, f"home_{show.key}").click()
    page.locator("h1", has_text="Train & compare").wait_for(timeout=60_000)
    poll(lambda: samples(page) > 0, 90, "the training to start by itself (no Train pressed)")
    assert_no_exception(page)
    # the page writes the config it trains into the URL (the fields that differ from the defaults)
    wanted = config_to_query(show.config, show.config.grid_spec())
    assert _query(page) == {k: str(v) for k, v in wanted.items()}, (_query(page), wanted)
    # and the training is of those controls (no change pending for a Reset)
    assert page.locator('[data-testid="stAlertContentInfo"]', has_text="apply on Reset").count() == 0
    return clicked


def _verdict(page) -> str:
    loc = page.locator(".st-key-verdict")
    return loc.first.inner_text() if loc.count() else ""


def test_see_mac_win_reaches_mac_ahead_with_its_why(page, app_url, artifacts):
    import pathlib

    pathlib.Path(SHOTS).mkdir(exist_ok=True)
    clicked = _open_from_home(page, app_url, showcase.WIN)
    poll(lambda: "MAC ahead" in _verdict(page), 120, 'the verdict to read "MAC ahead"')
    print(f"\nHome click to 'MAC ahead': {time.monotonic() - clicked:.1f} s")
    why = page.locator(".st-key-why").first.inner_text()
    assert "never sees a reward" in why and "reaches it" in why, why
    # the why box stands right under the verdict's
    boxes = page.evaluate(
        """() => ['verdict', 'why'].map(k => document.querySelector('.st-key-' + k).getBoundingClientRect().top)"""
    )
    assert boxes[0] < boxes[1], boxes
    poll(lambda: "finished" in page.locator(".st-key-progress .mac-lab-progress").inner_text(), 120, "the end")
    wait_idle(page, timeout=60)
    assert "MAC ahead" in _verdict(page)
    assert_no_exception(page)
    screenshot(page, f"{SHOTS}/train-win.png")


def test_see_them_tie_trains_the_paper_s_formulation(page, app_url, artifacts):
    _open_from_home(page, app_url, showcase.TIE)
    poll(lambda: "finished" in page.locator(".st-key-progress .mac-lab-progress").inner_text(), 120, "the end")
    wait_idle(page, timeout=60)
    assert "no clear difference" in _verdict(page), _verdict(page)
    assert "both see the rewards" in page.locator(".st-key-why").first.inner_text()
    assert_no_exception(page)
    screenshot(page, f"{SHOTS}/train-tie.png")


def test_home_shows_both_experiments(page, app_url):
    page.goto(app_url)
    wait_idle(page, timeout=60)
    for show in showcase.SHOWCASES:
        assert show.button in page.locator(f".st-key-home_{show.key} button").first.inner_text()
    assert_no_exception(page)
    screenshot(page, f"{SHOTS}/home.png")
