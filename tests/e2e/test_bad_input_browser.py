"""Bad input that only a real browser can give: clicks on the grid chart that would break the
map, numbers typed past a widget's bounds (the browser refuses them before they reach the server), and a
hostile upload through the real file picker. Each shows a message naming the setting and the rule, no
exception, and leaves the grid and the URL as they were. The whole session never talks to another host."""

from __future__ import annotations

import pytest
from st_browser import assert_no_exception, canvas_cell_xy, goto_page, screenshot, wait_idle

pytestmark = pytest.mark.browser


def _map_text(page) -> str:
    return page.locator('[data-testid="stTextArea"] textarea').first.input_value()


def _error(page, *says: str) -> str:
    loc = page.locator('[data-testid="stAlertContentError"]', has_text=says[-1]).first
    loc.wait_for(timeout=30_000)
    text = loc.inner_text()
    assert all(s in text for s in says), text
    return text


def _type_number(page, key: str, value: str) -> str:
    """Type `value` into the number input `key` and press Enter; return the browser's validation message."""
    field = page.locator(f".st-key-{key} input").first
    field.fill(value)
    field.press("Enter")
    wait_idle(page)
    assert field.get_attribute("aria-invalid") == "true", f"{key}: {value} was accepted"
    message = page.locator(f'[id="{field.get_attribute("aria-describedby")}"]').first.text_content()
    return message.strip()


def test_bad_clicks_numbers_and_uploads(page, app_url, artifacts, tmp_path):
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Grid builder")
    page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for()
    good = _map_text(page)

    # clicks: a wall on the only start, then on the only goal
    x, y = canvas_cell_xy(page, 0, 0)
    page.mouse.click(x, y)
    wait_idle(page)
    _error(page, "Brush:", "no start")
    page.mouse.wheel(0, 400)  # the goal's row is below the fold
    page.wait_for_timeout(300)
    x, y = canvas_cell_xy(page, 9, 9)
    page.mouse.click(x, y)
    wait_idle(page)
    _error(page, "Brush:", "no goal")
    assert _map_text(page) == good
    assert_no_exception(page)

    # a number past its bounds: refused by the browser with the rule; the server's grid is unchanged
    message = _type_number(page, "goal_reward", "500")
    assert "between -100.00 and 100.00" in message, message
    j_star = page.locator('[data-testid="stMetric"]', has_text="J* (optimal)").first.inner_text()
    assert "0.05556" in j_star, j_star

    # a hostile upload through the real file picker
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    page.locator('[data-testid="stFileUploader"] input[type="file"]').set_input_files(str(deep))
    wait_idle(page)
    _error(page, "Upload:", "nested 100000 levels deep")
    assert _map_text(page) == good
    assert_no_exception(page)
    screenshot(page, artifacts / "bad-input-builder.png")

    # the Train page: a budget and a seed count past their bounds never reach the URL
    goto_page(page, "Train & compare")
    url = page.url
    assert "between 1000 and 1000000000" in _type_number(page, "budget", "1000000000000").replace(",", "")
    assert "between 1 and 10" in _type_number(page, "seeds", "0")
    wait_idle(page)
    assert page.url == url and "budget" not in page.url
    assert_no_exception(page)
    screenshot(page, artifacts / "bad-input-train.png")

    # nothing phones home: every request went to the app's own server
    host = app_url.split("/")[2]
    others = sorted({u for u in requests if u.split("/")[2] != host and not u.startswith(("data:", "blob:"))})
    assert others == [], others
