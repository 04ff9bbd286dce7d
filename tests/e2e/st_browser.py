"""Helpers for driving a Streamlit app with Playwright (import: `from st_browser import wait_idle`)."""

from __future__ import annotations

import time


def wait_idle(page, timeout: float = 30.0, settle: float = 0.5) -> None:
    """Wait until Streamlit has finished running the script and stayed idle for `settle` seconds.

    The app root carries `data-test-script-state` (initial / running / notRunning / ...); idle means
    it is neither running nor about to rerun.
    """
    app = page.locator('[data-testid="stApp"]')
    app.wait_for(timeout=timeout * 1000)
    deadline = time.monotonic() + timeout
    quiet_since = None
    while time.monotonic() < deadline:
        state = app.get_attribute("data-test-script-state")
        if state in (None, "initial", "running", "rerunRequested"):
            quiet_since = None
        elif quiet_since is None:
            quiet_since = time.monotonic()
        elif time.monotonic() - quiet_since >= settle:
            return
        time.sleep(0.1)
    raise TimeoutError(f"Streamlit was still running after {timeout:.0f} s")


def goto_page(page, title: str) -> None:
    """Click the sidebar navigation link whose text is `title`, then wait for the rerun."""
    page.locator('[data-testid="stSidebarNav"] a', has_text=title).first.click()
    wait_idle(page)


def assert_no_exception(page) -> None:
    n = page.locator('[data-testid="stException"]').count()
    assert n == 0, page.locator('[data-testid="stException"]').first.inner_text()


def screenshot(page, path, width: int = 1400) -> None:
    """A screenshot of the whole page. Streamlit scrolls inside its own container, so Playwright's
    `full_page` sees only the viewport: grow the viewport to the content's height instead, then restore it."""
    old = page.viewport_size
    height = page.evaluate(
        """() => Math.max(...[...document.querySelectorAll('[data-testid="stMain"], [data-testid="stAppViewContainer"], section.main')]
                .map(e => e.scrollHeight), document.body.scrollHeight)"""
    )
    page.set_viewport_size({"width": width, "height": min(int(height) + 40, 8000)})
    page.wait_for_timeout(600)  # charts re-lay out to the new size
    page.screenshot(path=str(path))
    page.set_viewport_size(old)


def canvas_cell_xy(page, row: float, col: float) -> tuple[float, float]:
    """Screen coordinates of a point (row, col) of the builder's grid chart, from plotly's own axes
    (polled: right after a rerun the chart may still be re-creating its plot)."""
    js = """(rc) => {
        const gd = document.querySelector('.stPlotlyChart .js-plotly-plot');
        const fl = gd && gd._fullLayout;
        if (!fl || !fl.xaxis || !fl.yaxis || !fl.xaxis.l2p || fl.xaxis._offset === undefined) return null;
        const box = gd.getBoundingClientRect();
        return [box.left + fl.xaxis._offset + fl.xaxis.l2p(rc[1]), box.top + fl.yaxis._offset + fl.yaxis.l2p(rc[0])];
    }"""
    return tuple(page.wait_for_function(js, arg=[row, col], timeout=30_000).json_value())


def paint_cell(page, row: int, col: int, char: str = "#") -> None:
    """Click cell (row, col) of the builder's grid and wait until the map text shows `char` there."""
    x, y = canvas_cell_xy(page, row, col)
    page.mouse.click(x, y)
    page.wait_for_function(
        "(a) => document.querySelector('[data-testid=\"stTextArea\"] textarea').value.split('\\n')[a[0]][a[1]] === a[2]",
        arg=[row, col, char],
        timeout=30_000,
    )
    wait_idle(page)


# -- the Train page ----------------------------------------------------------------------------------
PROGRESS_NUMBER = '.st-key-progress [data-testid="stMetricValue"]'
PROGRESS_LABEL = '.st-key-progress [data-testid="stProgress"]'


def button(page, key: str):
    """The button with widget key `key` (with a tooltip Streamlit renders it twice: the first)."""
    return page.locator(f".st-key-{key} button").first


def click(page, key: str) -> None:
    """Click the button with widget key `key` (in the page, at once: Playwright's own click also waits for
    navigations to settle, which on a loaded machine can outlast the click's effect by far)."""
    button(page, key).evaluate("b => b.click()")


def samples(page) -> int:
    """The Train page's progress number (samples), or -1 while it is not on the page."""
    loc = page.locator(PROGRESS_NUMBER).first
    if loc.count() == 0:
        return -1
    text = loc.inner_text().strip().replace(",", "")
    return int(text) if text.isdigit() else -1


def progress_label(page) -> str:
    loc = page.locator(PROGRESS_LABEL)
    return loc.first.inner_text() if loc.count() else ""


def poll(predicate, timeout: float, what: str, interval: float = 0.25):
    """`predicate()`'s first truthy value within `timeout` seconds, else AssertionError naming `what`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def steady(page, quiet: float = 2.0, timeout: float = 60.0) -> int:
    """Wait until the progress number has not changed for `quiet` seconds; return it."""
    deadline = time.monotonic() + timeout
    last, since = samples(page), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.25)
        now = samples(page)
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet:
            return now
    raise AssertionError(f"the progress number kept changing for {timeout:.0f} s (last {last})")


def training(page, timeout: float = 60.0) -> int:
    """Wait until the page shows a running training that has processed samples; return the number."""
    poll(lambda: "running" in progress_label(page), timeout, "the label to say running")
    return poll(lambda: samples(page) if samples(page) > 0 else None, timeout, "samples to be processed")


def grows(page, timeout: float = 60.0) -> int:
    """Wait until the progress number grows past its current value; return the new value."""
    start = samples(page)
    return poll(lambda: (s := samples(page)) > start and s, timeout, f"the progress number to grow past {start}")
