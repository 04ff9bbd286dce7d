"""The Train page's downloads of a session's runs (results CSV, HTML report), served by the server's route
`ROUTE` and made when they are asked for, with every point recorded by then.

Made at the click and served by the route, a file is never made for nobody (a report is ~1.5 s of pure Python)
and never lost: Streamlit keeps a file made at a click unreferenced until the browser fetches it, and every
script run of any session collects such files, so with many live pages such a download could vanish first.
Nor does the page rerun to offer a file: the buttons are links to the route, the same while training and paused.

A file is found by the session's live feed token (`ui.live_feed.LiveFeed.token`): a link of a page whose runs
were reset, or whose session ended, gets a page saying so.
"""

from __future__ import annotations

import asyncio
import html
import multiprocessing
import sys
import types
from concurrent.futures import ProcessPoolExecutor
from urllib.parse import urlencode

import streamlit as st
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import HTMLResponse, Response

from mac_core.learning.trainer import Trainer
from mac_core.presentation import report

from .live_chart import served_path
from .live_feed import LiveFeed, feeds

ROUTE = "/download"
"""The route the Train page's download links point at (`download_route`)."""

FILES = {"results": ("mac_lab_results.csv", "text/csv"), "report": ("mac_lab_report.html", "text/html")}
"""What the route serves: name -> (file name, media type)."""

GONE = (
    "<!doctype html><title>MAC Lab: nothing to download</title><p>These runs are gone: they were reset, or their "
    "page was closed. Download from the Train page that shows the runs.</p>"
)


def url(feed: LiveFeed, file: str) -> str:
    """The link to `file` (a key of `FILES`) of `feed`'s runs, under the server's base path."""
    return served_path(f"{ROUTE}?" + urlencode({"token": feed.token, "file": file}))


def report_title(tr: Trainer) -> str:
    return f"MAC Lab: {tr.spec.name or 'custom grid'}"


@st.cache_resource(show_spinner=False)
def report_pool() -> ProcessPoolExecutor:
    """One process per server that makes the HTML reports, one at a time: a report is ~1.5 s of pure Python (its
    figures), and made in the server's own interpreter it would hold every page back while it is made. Off in
    this process it takes the spare core.

    The process is started here, at once: a "spawn" child imports the parent's `__main__`, which during a script
    run is the app's script (Streamlit's module for it), so `__main__` is a bare module while it starts."""
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        pool.submit(int).result()
    finally:
        sys.modules["__main__"] = main
    return pool


async def _contents(tr: Trainer, file: str) -> str:
    results = await run_in_threadpool(tr.results)
    if file == "results":
        return await run_in_threadpool(results.csv_text)
    pool = await run_in_threadpool(report_pool)
    return await asyncio.wrap_future(pool.submit(report.report_html, results, report_title(tr)))


async def download_route(request: Request) -> Response:
    """`ROUTE?token=…&file=results|report`: the file of the feed's runs as they are now, as an attachment; a page
    saying why for a token no feed holds, or a file that cannot be made."""
    feed = feeds().get(request.query_params.get("token", ""))
    file = request.query_params.get("file", "")
    if feed is None or file not in FILES:
        return HTMLResponse(GONE, status_code=404, headers={"Cache-Control": "no-store"})
    try:
        body = await _contents(feed.trainer, file)
    except Exception as e:  # the page says why; the next click tries again
        message = f"<!doctype html><title>MAC Lab</title><p>The file could not be made: {html.escape(f'{type(e).__name__}: {e}')}</p>"
        return HTMLResponse(message, status_code=500, headers={"Cache-Control": "no-store"})
    name, media = FILES[file]
    headers = {"Content-Disposition": f'attachment; filename="{name}"', "Cache-Control": "no-store"}
    return Response(body, media_type=media, headers=headers)
