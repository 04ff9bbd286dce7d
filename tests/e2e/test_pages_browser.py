"""The builder, mixing, theory and home pages in a real browser: clicks register, nothing crashes."""

from __future__ import annotations

import json

import pytest
from st_browser import assert_no_exception, canvas_cell_xy, goto_page, paint_cell, screenshot, wait_idle

pytestmark = pytest.mark.browser

PAGES = ["Home", "Grid builder", "Train & compare", "MLMC estimator lab", "Mixing explorer", "Paper & theory"]


def _map_text(page) -> str:
    return page.locator('[data-testid="stTextArea"] textarea').first.input_value()


def test_click_paints_a_cell(page, app_url, artifacts):
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Grid builder")
    page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for()
    before = _map_text(page).splitlines()
    assert before[3][4] == "."
    screenshot(page, artifacts / "builder-before.png")

    paint_cell(page, 3, 4)
    after = _map_text(page).splitlines()
    assert after[3][4] == "#"
    assert sum(row.count("#") for row in after) == 1
    assert "99" in page.locator('[data-testid="stMetric"]').first.inner_text()  # states 100 -> 99

    # a different brush and a click near the corner of another cell: the start moves there
    page.locator('[data-testid="stRadio"] label', has_text="start (S)").click()
    wait_idle(page)
    x, y = canvas_cell_xy(page, 5.3, 6.3)
    page.mouse.click(x, y)
    page.wait_for_function(
        "() => (document.querySelector('[data-testid=\"stTextArea\"] textarea')?.value.split('\\n')[5] || '')[6] === 'S'",
        timeout=15_000,
    )
    wait_idle(page)
    rows = _map_text(page).splitlines()
    assert rows[0][0] == "." and rows[5][6] == "S" and rows[3][4] == "#"
    assert_no_exception(page)
    screenshot(page, artifacts / "builder-after-clicks.png")


def test_invalid_text_shows_error(page, app_url, artifacts):
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Grid builder")
    area = page.locator('[data-testid="stTextArea"] textarea').first
    area.fill("S.#\n##G")
    area.press("Control+Enter")
    wait_idle(page)
    err = page.locator('[data-testid="stAlertContentError"]').first
    err.wait_for()
    assert "cannot be reached" in err.inner_text()
    assert_no_exception(page)
    screenshot(page, artifacts / "builder-invalid.png")


def test_every_page_renders_without_exception(page, app_url, artifacts):
    page.goto(app_url)
    wait_idle(page)
    for title in PAGES:
        goto_page(page, title)
        page.locator("h1").first.wait_for()
        wait_idle(page, timeout=60)
        assert_no_exception(page)
        slug = title.lower().replace(" & ", "-").replace(" ", "-")
        screenshot(page, artifacts / f"page-{slug}.png")
    json.dumps(PAGES)
