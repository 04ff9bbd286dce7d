"""The Train page's download route: the files of a session's runs as they are when asked for, and a clear page
for a link whose runs are gone."""

from __future__ import annotations

import asyncio
import concurrent.futures
import csv
import io
import re

import pytest
from starlette.requests import Request

from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.presentation import report
from mac_core.serving.slots import TrainingSlots
from ui import downloads, live_feed


@pytest.fixture(scope="module")
def trainer():
    tr = Trainer(TrainConfig(map="paper-6x6", t_max=8, seeds=(0, 1), budget=4_000, record_points=20))
    tr.advance(2_000)
    return tr


@pytest.fixture
def threads(monkeypatch):
    """Reports made in a thread of this process instead of the server's report process (same code, no spawn)."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        monkeypatch.setattr(downloads, "report_pool", lambda: pool)
        yield pool


def _ask(query: str):
    """The route's response to `query`, on an event loop of its own (see tests/test_live_feed.py)."""
    request = Request({"type": "http", "method": "GET", "path": downloads.ROUTE, "query_string": query.encode()})
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, downloads.download_route(request)).result()


def _without_div_ids(html: str) -> str:
    """The report with its plots' random element ids taken out."""
    return re.sub(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", "", html)


def test_the_results_are_every_recorded_point_as_an_attachment(trainer):
    feed = live_feed.LiveFeed(trainer, {}, lambda: TrainingSlots(1))
    response = _ask(f"token={feed.token}&file=results")
    assert response.status_code == 200 and response.media_type == "text/csv"
    assert response.headers["content-disposition"] == 'attachment; filename="mac_lab_results.csv"'
    text = response.body.decode()
    assert text == trainer.results().csv_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert {(r["method"], r["seed"]) for r in rows} == {(m, str(s)) for m in ("mac", "vanilla") for s in (0, 1)}
    assert max(int(r["samples"]) for r in rows) == max(r.state.samples for r in trainer.runs)


def test_the_report_is_made_when_asked_for_with_the_samples_reached(trainer, threads):
    feed = live_feed.LiveFeed(trainer, {}, lambda: TrainingSlots(1))
    response = _ask(f"token={feed.token}&file=report")
    assert response.status_code == 200 and response.media_type == "text/html"
    assert response.headers["content-disposition"] == 'attachment; filename="mac_lab_report.html"'
    html = response.body.decode()
    same = report.report_html(trainer.results(), "MAC Lab: paper-6x6")
    assert _without_div_ids(html) == _without_div_ids(same)
    assert "<title>MAC Lab: paper-6x6" in html


def test_a_link_whose_runs_are_gone_gets_a_page_saying_so(trainer):
    feed = live_feed.LiveFeed(trainer, {}, lambda: TrainingSlots(1))
    assert _ask(f"token={feed.token}&file=nonsense").status_code == 404
    feed.drop()  # Reset
    for query in (f"token={feed.token}&file=results", "token=nonsense&file=report", ""):
        response = _ask(query)
        assert response.status_code == 404 and b"These runs are gone" in response.body


def test_a_file_that_cannot_be_made_says_why(trainer, threads, monkeypatch):
    def broken(results, title):
        raise ValueError("no <figures> today")

    monkeypatch.setattr(report, "report_html", broken)
    feed = live_feed.LiveFeed(trainer, {}, lambda: TrainingSlots(1))
    response = _ask(f"token={feed.token}&file=report")
    assert response.status_code == 500
    assert b"The file could not be made: ValueError: no &lt;figures&gt; today" in response.body


def test_a_link_is_under_the_server_s_base_path(trainer, monkeypatch):
    feed = live_feed.LiveFeed(trainer, {}, lambda: TrainingSlots(1))
    monkeypatch.setattr(downloads.st, "get_option", {"server.baseUrlPath": "/lab/"}.get)
    assert downloads.url(feed, "report") == f"/lab/download?token={feed.token}&file=report"
