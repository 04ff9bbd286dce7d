"""Lesson 1 followed in a real browser, as a student would: Home → Start lesson 1 → one click per step, the
numbers the step's text promises on the page it opens, Next in the sidebar; a 1280×720 screenshot a step."""

from __future__ import annotations

import re

import pytest
from st_browser import assert_no_exception, wait_idle

from mac_core.presentation.lessons import MIXING

pytestmark = pytest.mark.browser

# what each step of lesson 1 says the page shows (its checks assert the same numbers on the data)
EXPECTED = [
    ("Grid builder", "τ_mix (uniform)", "64 steps"),
    ("Grid builder", "τ_mix (uniform)", "242 steps"),
    ("Grid builder", "τ_mix (uniform)", "112 steps"),
    ("Mixing explorer", "τ_mix(π_β)", "33"),
    ("Mixing explorer", "τ_mix(π_β)", "846"),
]


def _metric(page, label: str) -> str:
    box = page.locator('[data-testid="stMetric"]', has_text=label).first
    return box.locator('[data-testid="stMetricValue"]').inner_text().strip()


def _click(page, key: str) -> None:
    page.locator(f".st-key-{key} button").first.click()
    wait_idle(page)


def _wait_metric(page, label: str, value: str) -> None:
    page.wait_for_function(
        """([label, value]) => [...document.querySelectorAll('[data-testid="stMetric"]')].some(
               m => m.innerText.includes(label) && m.querySelector('[data-testid="stMetricValue"]')?.innerText.trim() === value)""",
        arg=[label, value],
        timeout=30_000,
    )


def test_lesson_1_step_by_step(browser, app_url, artifacts):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, device_scale_factor=1)
    page = context.new_page()
    page.set_default_timeout(30_000)
    try:
        page.goto(app_url)
        wait_idle(page)
        _click(page, "home_lesson1")
        assert page.locator("h1").first.inner_text().strip() == "Lessons"
        for k, (step, (title, label, value)) in enumerate(zip(MIXING.steps, EXPECTED, strict=True)):
            heading = page.locator(".st-key-lesson_step h3").first.inner_text()
            assert heading.startswith(f"Step {k + 1} of 5: {step.title}")
            page.screenshot(path=str(artifacts / f"lesson1-step{k + 1}-text.png"))
            _click(page, "lesson_run")
            assert page.locator("h1").first.inner_text().strip() == title
            _wait_metric(page, label, value)
            guide = page.locator(".st-key-lesson_guide").first.inner_text()
            assert f"Lesson 1, step {k + 1} of 5" in guide and re.sub(r"\*", "", step.watch)[:40] in guide
            assert_no_exception(page)
            page.screenshot(path=str(artifacts / f"lesson1-step{k + 1}.png"))
            if k == 2:  # "Drag Stick probability to 0: back to 64 ... to 0.95: 194"
                thumb = page.locator('[data-testid="stSlider"]', has_text="Stick probability").get_by_role("slider")
                thumb.focus()
                thumb.press("Home")
                wait_idle(page)
                _wait_metric(page, label, "64 steps")
                thumb.press("End")
                for _ in range(4):
                    thumb.press("ArrowLeft")
                wait_idle(page)
                _wait_metric(page, label, "194 steps")
                page.screenshot(path=str(artifacts / "lesson1-step3-stick095.png"))
            if k + 1 < len(MIXING.steps):
                _click(page, "lesson_bar_next")
                assert page.locator("h1").first.inner_text().strip() == "Lessons"
        assert page.locator(".st-key-lesson_bar_next button").first.is_disabled()  # the last step
    finally:
        context.close()


def test_lesson_3_step_2_in_the_live_app(page, app_url, artifacts):
    """The restart step, trained in the browser: the page's own verdict and numbers are the step's claims."""
    from mac_core.presentation.lessons import CLAIM

    page.goto(app_url + "/lessons")
    wait_idle(page)
    page.locator('[data-testid="stSelectbox"]').first.click()
    page.get_by_role("option", name=CLAIM.title).click()
    wait_idle(page)
    _click(page, "lesson_next")
    assert CLAIM.steps[1].title in page.locator(".st-key-lesson_step h3").first.inner_text()
    _click(page, "lesson_run")
    assert page.locator("h1").first.inner_text().strip() == "Train & compare"
    _click(page, "train_start")
    page.wait_for_function("() => document.body.innerText.includes('samples per run — finished')", timeout=180_000)
    wait_idle(page)
    verdict = page.locator(".st-key-verdict").first.inner_text()
    assert "Verdict at 1,000,000 samples per run: MAC ahead." in verdict
    assert "Vanilla AC: J/J* = 0.047" in verdict
    assert_no_exception(page)
    page.screenshot(path=str(artifacts / "lesson3-step2-trained.png"))
