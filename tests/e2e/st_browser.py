"""Starting the app and the browser, and driving the app with Playwright (import: `from st_browser import ...`).

The browser tests' conftest, the load harness (`tests/load/harness.py`) and `measure.py` all start the app
with `serve()` and Chromium with `launch()`; `in_thread` runs Playwright off a thread whose asyncio loop is
taken (a whole pytest run: the browser tests' session-wide Playwright owns the main thread's loop).
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.request

# -- starting the app and the browser ---------------------------------------------------------------
ROOT = pathlib.Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Debian's Chromium, headless, asking nothing of any other host."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve(
    env: dict | None = None,
    log_name: str = "streamlit.log",
    warm: bool = True,
    port: int | None = None,
    root: pathlib.Path | None = None,
):
    """`streamlit run app.py` on a loopback port (a free one unless `port`), its output in artifacts/`log_name`;
    waits for /_stcore/health, yields (url, process), then stops it. `env` adds environment variables; `root`
    is the checkout whose app.py runs (default: this one).

    `warm` fills numba's cache first (in a subprocess): on a fresh machine the compile would otherwise
    happen in the middle of the first tests (~15 s)."""
    root = root or ROOT
    if warm:
        subprocess.run(
            [sys.executable, "-c", "from mac_core.learning.trainer import warmup; warmup()"], cwd=root, check=True
        )
    port = port or free_port()
    ARTIFACTS.mkdir(exist_ok=True)
    log = open(ARTIFACTS / log_name, "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "streamlit",
            "run",
            "app.py",
            "--server.address",
            "127.0.0.1",
            "--server.port",
            str(port),
            "--server.headless",
            "true",
            "--browser.gatherUsageStats",
            "false",
            "--server.fileWatcherType",
            "none",
        ],
        cwd=root,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, **(env or {})},
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"streamlit exited with code {proc.returncode}; see artifacts/{log_name}")
            try:
                with urllib.request.urlopen(url + "/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"streamlit did not become healthy within 60 s; see artifacts/{log_name}")
            time.sleep(0.05)
        yield url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def chromium_path() -> str | None:
    """Debian's chromium (Playwright's own browser download does not work here), or None."""
    return shutil.which("chromium")


def launch(playwright):
    """Headless Debian Chromium through a started Playwright (`sync_playwright().start()` or its `with`)."""
    chromium = chromium_path()
    if chromium is None:
        raise FileNotFoundError("chromium is not on PATH (apt-get install -y chromium)")
    return playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS, headless=True)


def in_thread(fn):
    """fn() in a fresh thread: Playwright's sync API refuses to start where an asyncio loop already runs, as
    it does in the main thread once the browser tests' session-wide Playwright is up (a whole pytest run)."""
    out = {}

    def target():
        try:
            out["value"] = fn()
        except BaseException as e:  # re-raised in the caller's thread, with its traceback
            out["error"] = e

    t = threading.Thread(target=target, name="playwright")
    t.start()
    t.join()
    if "error" in out:
        raise out["error"]
    return out.get("value")


# -- driving a page -----------------------------------------------------------------------------------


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


def click_cell(page, row: int, col: int, done: str, arg=None) -> None:
    """Click cell (row, col) of the builder's grid and wait until the JS predicate `done` (called with `arg`)
    holds. On a loaded machine plotly may not listen yet when the canvas first appears, so a click that changed
    nothing within 10 s is repeated (at most 3 clicks: give it a click whose repeat changes nothing more, and
    a cell whose predicate holds is never clicked again)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for attempt in range(3):
        if attempt and page.evaluate(done, arg):
            break
        x, y = canvas_cell_xy(page, row, col)
        page.mouse.click(x, y)
        try:
            page.wait_for_function(done, arg=arg, timeout=10_000)
            break
        except PlaywrightTimeout:
            if attempt == 2:
                raise
    wait_idle(page)


def paint_cell(page, row: int, col: int, char: str = "#") -> None:
    """Click cell (row, col) of the builder's grid and wait until the map text shows `char` there (painting is
    idempotent, so `click_cell` may repeat the click)."""
    # (the map box is briefly absent while the page redraws: not painted yet, rather than an error)
    painted = """(a) => { const t = document.querySelector('[data-testid="stTextArea"] textarea');
        return !!t && (t.value.split('\\n')[a[0]] || '')[a[1]] === a[2]; }"""
    click_cell(page, row, col, painted, [row, col, char])


# -- the Train page ----------------------------------------------------------------------------------
PROGRESS_NUMBER = ".st-key-progress .mac-lab-metric-value"
PROGRESS_LABEL = ".st-key-progress .mac-lab-progress"


def button(page, key: str):
    """The button (or link button) with widget key `key` (with a tooltip Streamlit renders it twice: the first)."""
    return page.locator(f".st-key-{key} button, .st-key-{key} a").first


def click(page, key: str) -> None:
    """Click the button with widget key `key` (in the page, at once: Playwright's own click also waits for
    navigations to settle, which on a loaded machine can outlast the click's effect by far)."""
    button(page, key).evaluate("b => b.click()")


def record_errors(page) -> list[str]:
    """Collect `page`'s uncaught exceptions and console errors (not the 404s of absent assets) in a list kept
    as `page.__dict__["_errors"]`, for a failure's report (e.g. why a page went white, or a lost websocket)."""
    errors = page.__dict__["_errors"] = []
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.on(
        "console", lambda m: errors.append(f"console: {m.text}") if m.type == "error" and "404" not in m.text else None
    )
    return errors


CLICK = """(sel) => { const el = document.querySelector(sel); if (!el) return null;
    const t = performance.now(); el.click(); return t; }"""
"""Click `sel` now and return the page's time of the click, or null while the page (mid-redraw) lacks it."""


def click_at(page, selector: str) -> float:
    """Click `selector` as soon as the page shows it; the page's time of the click (for click-to-effect
    timings: a page redrawing when its turn comes has the button back within moments; Playwright's own
    click would wait too, but would not say when it clicked)."""
    return poll(lambda: page.evaluate(CLICK, selector), 60, f"{selector} to click", interval=0.05)


CLICK_TO_TEXT = """async ([sel, target, text, timeout]) => {
    const b = document.querySelector(sel);
    if (!b) return null;
    return await new Promise((resolve, reject) => {
        const t0 = performance.now();
        const shown = () => [...document.querySelectorAll(target)].some(e => e.textContent.includes(text));
        const obs = new MutationObserver(() => { if (shown()) { obs.disconnect(); resolve(performance.now() - t0); } });
        obs.observe(document.body, {subtree: true, childList: true, characterData: true, attributes: true});
        setTimeout(() => { obs.disconnect(); reject(new Error(`no "${text}" in ${target}`)); }, timeout);
        b.click();
    });
}"""


def click_to_text(page, selector: str, target: str, text: str, timeout: float = 60.0) -> float:
    """Click `selector` as soon as the page shows it and return the seconds until an element matching `target`
    shows `text`, on the page's own clock (a MutationObserver sees the change when it is made: no polling delay
    of the test's own)."""
    ms = poll(lambda: page.evaluate(CLICK_TO_TEXT, [selector, target, text, 1000 * timeout]), timeout, selector, 0.05)
    return ms / 1000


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
