"""Bad input that only a real browser can give: clicks on the grid chart that would break the
map, number boxes cleared or typed past their range (Enter or Tab), and a hostile upload through the real
file picker. Each shows a message naming the setting and the rule, no exception, and leaves the grid and
the URL as they were; a number box goes back to the value in use. The whole session never talks to
another host."""

from __future__ import annotations

import pytest
from st_browser import assert_no_exception, click_cell, goto_page, screenshot, wait_idle

pytestmark = pytest.mark.browser


def _map_text(page) -> str:
    return page.locator('[data-testid="stTextArea"] textarea').first.input_value()


def _error(page, *says: str) -> str:
    loc = page.locator('[data-testid="stAlertContentError"]', has_text=says[-1]).first
    loc.wait_for(timeout=30_000)
    text = loc.inner_text()
    assert all(s in text for s in says), text
    return text


ERROR_SHOWN = """(text) => [...document.querySelectorAll('[data-testid="stAlertContentError"]')]
    .some((e) => e.innerText.includes(text))"""
"""A JS predicate: an error message on the page says `text`."""


def _type_number(page, key: str, value: str, press: str = "Enter") -> tuple[str, str]:
    """Type `value` into the number box `key` and press `press`; return (what the box then holds, the
    box's message, "" if none)."""
    field = page.locator(f".st-key-{key} input").first
    field.fill(value)
    field.press(press)
    wait_idle(page)
    warnings = page.locator('[data-testid="stAlertContentWarning"]').all_inner_texts()
    return field.input_value(), " ".join(warnings)


def test_bad_clicks_numbers_and_uploads(page, app_url, artifacts, tmp_path):
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Grid builder")
    page.locator(".stPlotlyChart .js-plotly-plot").first.wait_for()
    good = _map_text(page)

    # clicks: a wall on the only start, then on the only goal (refused: a repeated click changes nothing more)
    click_cell(page, 0, 0, ERROR_SHOWN, "no start")
    _error(page, "Brush:", "no start")
    page.mouse.wheel(0, 400)  # the goal's row is below the fold
    page.wait_for_timeout(300)
    click_cell(page, 9, 9, ERROR_SHOWN, "no goal")
    _error(page, "Brush:", "no goal")
    assert _map_text(page) == good
    assert_no_exception(page)

    # numbers: cleared (Enter or Tab) or out of range, the box goes back to the value the grid keeps and says so
    def j_star():
        return page.locator('[data-testid="stMetric"]', has_text="J* (optimal)").first.inner_text()

    for typed, press, says in (
        ("", "Tab", "the box was left empty (it takes -100 to 100); the grid keeps 1."),
        ("", "Enter", "the box was left empty"),
        ("1e9", "Enter", "1,000,000,000 is outside -100 to 100; the grid keeps 1."),
        ("500", "Tab", "500 is outside -100 to 100"),
    ):
        box, message = _type_number(page, "goal_reward", typed, press)
        assert box == "1.00" and f"Goal reward: {says}" in message, (typed, press, box, message)
        assert "0.05556" in j_star(), j_star()  # J* of the grid in use: goal reward 1
    box, message = _type_number(page, "goal_reward", "2", "Tab")  # a good value is used, silently
    assert box == "2.00" and message == "" and "0.1111" in j_star(), (box, message, j_star())
    box, message = _type_number(page, "n_rows", "0")
    assert box == "10" and "Rows: 0 is outside 1 to 60; the box keeps 10." in message, message

    # a hostile upload through the real file picker
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    page.locator('[data-testid="stFileUploader"] input[type="file"]').set_input_files(str(deep))
    wait_idle(page)
    _error(page, "Upload:", "nested 100000 levels deep")
    assert _map_text(page) == good
    assert_no_exception(page)
    screenshot(page, artifacts / "bad-input-builder.png")

    # the Train page: bad seeds and budgets go back to the value Train uses, and never reach the URL
    goto_page(page, "Train & compare")
    url = page.url
    box, message = _type_number(page, "budget", "1000000000000")
    assert box == "10000000", box
    assert "Sample budget per run: 1,000,000,000,000 is outside 1,000 to 1,000,000,000; Train uses 10,000,000." in (
        message
    )
    for typed, press in (("100", "Enter"), ("0", "Tab"), ("", "Tab")):
        box, message = _type_number(page, "seeds", typed, press)
        assert box == "5" and "Seeds: " in message and "Train uses 5." in message, (typed, box, message)
        assert "between 1 and 10" not in message
    wait_idle(page)
    assert page.url == url and "budget" not in page.url and "seeds" not in page.url
    assert_no_exception(page)
    screenshot(page, artifacts / "bad-input-train.png")
    box, message = _type_number(page, "seeds", "2", "Tab")  # a good value: used, and in the URL
    assert box == "2" and message == ""
    page.wait_for_function("() => location.href.includes('seeds=2')", timeout=10_000)

    # nothing phones home: every request went to the app's own server
    host = app_url.split("/")[2]
    others = sorted({u for u in requests if u.split("/")[2] != host and not u.startswith(("data:", "blob:"))})
    assert others == [], others
