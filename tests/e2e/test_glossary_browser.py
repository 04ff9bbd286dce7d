"""Hover definitions in a real browser: the help icon beside a text that prints symbols shows the glossary's
definitions of them, and the sidebar's Symbols box lists every symbol."""

from __future__ import annotations

import pytest
from st_browser import assert_no_exception, goto_page, screenshot, wait_idle

from mac_core import glossary as G

pytestmark = pytest.mark.browser


def _tooltip(page, container: str, has_text: str) -> str:
    """Hover the help icon of the first `container` element showing `has_text`; the tooltip's text."""
    el = page.locator(container, has_text=has_text).first
    el.locator('[data-testid="stTooltipIcon"]').first.hover()
    tip = page.locator('[data-testid="stTooltipContent"]').first
    tip.wait_for(timeout=10_000)
    return tip.inner_text()


def _definition(symbol: str) -> str:
    t = G.term(symbol)
    return f"{t.symbol}: {t.meaning}"


def test_hovering_a_text_defines_its_symbols(page, app_url, artifacts):
    page.goto(app_url)
    wait_idle(page)
    goto_page(page, "Mixing explorer")
    text = _tooltip(page, '[data-testid="stMarkdown"]', "The mixing time τ_mix(θ)")
    for symbol in ("τ_mix", "θ", "π_β"):
        assert _definition(symbol) in text, (symbol, text)
    screenshot(page, artifacts / "glossary-mixing-tooltip.png")
    page.mouse.move(0, 0)

    goto_page(page, "Grid builder")
    text = _tooltip(page, '[data-testid="stMetric"]', "τ_mix (uniform)")
    for symbol in ("Pᵗ", "d", "TV", "τ_mix"):
        assert _definition(symbol) in text, (symbol, text)
    page.mouse.move(0, 0)

    page.locator('[data-testid="stSidebar"] summary', has_text="Symbols").first.click()
    box = page.locator('[data-testid="stSidebar"] [data-testid="stExpander"]', has_text="Symbols").first
    page.wait_for_timeout(500)
    listed = box.inner_text()
    for symbol in ("d", "Pᵗ", "TV", "η", "J_t", "noise floor", "J*", "ω", "T_max", "N", "∇J"):
        assert _definition(symbol) in listed, symbol
    assert_no_exception(page)
