"""Real-browser fixtures: a `streamlit run app.py` server and a headless Debian Chromium page.

Fixtures: `app_url` (session: the server's base URL), `browser` (session), `page` (a fresh page per test),
`artifacts` (the directory for screenshots); a failing test leaves a screenshot of its page there. The app and
Chromium are started by `st_browser.py`, which also has the page helpers (`wait_idle`, `goto_page`,
`assert_no_exception`, ...); import them with `from st_browser import ...` (this folder is on sys.path).

Tests using them are marked `browser`. Locally they skip with the reason when chromium or playwright is
missing; with CI=true that is a failure instead.
"""

from __future__ import annotations

import os
import pathlib

import pytest
from st_browser import ARTIFACTS, chromium_path, launch, record_errors, serve


def pytest_collection_modifyitems(items):
    here = pathlib.Path(__file__).parent
    for item in items:
        if pathlib.Path(str(item.fspath)).is_relative_to(here):
            item.add_marker(pytest.mark.browser)


def _unavailable(reason: str):
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"browser tests are required in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def app_url():
    """The app on a free port (`st_browser.serve`, numba's cache filled first), for the whole session."""
    # one training at a time, whatever the machine's cores: tests see trainings take turns (the label says so)
    with serve(env={"MACLAB_TRAINING_SLOTS": "1"}) as (url, _):
        yield url


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (pip install playwright)")
    if chromium_path() is None:
        _unavailable("chromium is not on PATH (apt-get install -y chromium)")
    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing browser test leaves a screenshot of its page (artifacts/failed-<test>.png) and reports the
    page's uncaught exceptions and console errors."""
    report = yield
    pg = item.funcargs.get("page") if report.when == "call" and report.failed else None
    if pg is not None:
        errors = pg.__dict__.get("_errors", [])
        if errors:  # e.g. why a page went white (a frontend exception)
            report.sections.append(("page errors", "\n".join(errors[-20:])))
        try:
            ARTIFACTS.mkdir(exist_ok=True)
            pg.screenshot(path=str(ARTIFACTS / f"failed-{item.name}.png"), timeout=10_000)
        except Exception as e:  # the page may be gone; the failure itself is what matters
            report.sections.append(("screenshot", f"no screenshot: {e}"))
    return report


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, device_scale_factor=1)
    pg = context.new_page()
    pg.set_default_timeout(30_000)
    record_errors(pg)  # shown with a failure
    yield pg
    context.close()


@pytest.fixture(scope="session")
def artifacts() -> pathlib.Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
