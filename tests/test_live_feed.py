"""The Train page's live feed: what its route answers a training page's poller, and that it is what the page's own
runs draw (one code path)."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import types

import pytest
from starlette.requests import Request

from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.presentation import figures
from mac_core.serving.slots import TrainingSlots
from ui import live_feed


@pytest.fixture(scope="module")
def trainer():
    tr = Trainer(TrainConfig(map="paper-6x6", t_max=8, seeds=(0, 1), budget=4_000, record_points=20))
    tr.advance(2_000)
    return tr


def _feed(tr, running: bool) -> live_feed.LiveFeed:
    feed = live_feed.LiveFeed(tr, {}, lambda: TrainingSlots(1))
    feed.worker = types.SimpleNamespace(running=running, stop_asked=not running)
    return feed


def _ask(query: str) -> dict:
    """The route's answer to `query`, on an event loop of its own (in a whole run, a browser test's Playwright
    may have left one running in this thread)."""
    request = Request({"type": "http", "method": "GET", "path": live_feed.ROUTE, "query_string": query.encode()})
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        response = pool.submit(asyncio.run, live_feed.feed_route(request)).result()
    return json.loads(response.body)


def test_the_route_answers_the_readout_and_each_rebuilt_figure_once(trainer):
    feed = _feed(trainer, running=True)
    # a chart never built (drawn empty while trainings share the server) waits one period, as a drawn one does
    assert _ask(f"token={feed.token}&since=0")["figures"] == {}
    feed.born -= 60.0  # a feed older than every period
    first = _ask(f"token={feed.token}&since=0")
    per_run = live_feed.samples_per_run(trainer)
    assert first["running"] is True and first["period"] == live_feed.PROGRESS_PERIOD
    assert first["readout"] == live_feed.readout(trainer, True)
    assert first["readout"]["metrics"][0] == {
        "label": "samples per run",
        "value": f"{per_run:,}",
        "help": first["readout"]["metrics"][0]["help"],
    }
    assert first["readout"]["text"] == f"{per_run:,} of 4,000 samples per run — running"
    # one figure built per answer (the readout never waits for several), the oldest first; then the next ones
    assert len(first["figures"]) == 1
    seen = dict(first["figures"])
    since = max(f["stamp"] for f in seen.values())
    for _ in range(len(feed.charts())):
        answer = _ask(f"token={feed.token}&since={since}")
        assert all(f["stamp"] > since for f in answer["figures"].values())
        seen.update(answer["figures"])
        since = max([since, *(f["stamp"] for f in answer["figures"].values())])
    assert set(seen) == {"chart_J", "chart_metrics", "chart_rollouts", "grid_mac", "grid_vanilla"}
    J = figures.learning_figure(trainer.table(), trainer.j_star, j_min=trainer.j_min, stopped=set())
    assert json.loads(seen["chart_J"]["figure"]) == json.loads(J.to_json())  # the core's figure, as the page draws it
    # nothing moved: nothing is sent again
    assert _ask(f"token={feed.token}&since={since}")["figures"] == {}


def test_a_page_and_the_route_share_the_figures(trainer):
    """A figure the route built is the one a run of the page draws (same cache, same stamp): a rerun never sends
    a chart an older figure than the feed has."""
    feed = _feed(trainer, running=True)
    feed.born -= 60.0
    sent = _ask(f"token={feed.token}&since=0")["figures"]
    (key,) = sent
    figure, stamp = feed.figure(feed.charts()[key], min_age=0.0)
    assert (figure, stamp) == (sent[key]["figure"], sent[key]["stamp"])


def test_a_paused_feed_sends_the_readout_alone_and_a_dropped_one_is_gone(trainer):
    feed = _feed(trainer, running=False)
    answer = _ask(f"token={feed.token}&since=0")
    assert answer["running"] is False and answer["figures"] == {}
    assert answer["readout"]["text"].endswith(" — paused")
    feed.drop()
    assert _ask(f"token={feed.token}&since=0") == {"gone": True}
    assert _ask("token=nonsense&since=zzz") == {"gone": True}
    feed = _feed(trainer, running=False)
    assert _ask(f"token={feed.token}&since=nan")["running"] is False  # a strange `since` is taken as 0


def test_the_registry_holds_feeds_weakly(trainer):
    """A feed goes with its session's state: the registry does not keep it alive."""
    import gc

    feed = _feed(trainer, running=False)
    token = feed.token
    assert live_feed.feeds()[token] is feed
    del feed
    gc.collect()
    assert token not in live_feed.feeds()
    assert _ask(f"token={token}") == {"gone": True}


def test_the_poller_is_told_to_rerun_the_page_only_for_a_run_that_ended_by_itself(trainer):
    """Stopped by a click (Pause, Step, Reset), the click's own rerun redraws the page: the answer says the run
    no longer trains but not that it ended, so the poller stops without a second rerun. Ended by itself (the
    budget, an error), the poller's trigger is what redraws the buttons."""
    feed = _feed(trainer, running=True)
    assert _ask(f"token={feed.token}&since=0")["ended"] is False
    feed.worker = types.SimpleNamespace(running=False, stop_asked=True)
    answer = _ask(f"token={feed.token}&since=0")
    assert answer["running"] is False and answer["ended"] is False
    feed.worker = types.SimpleNamespace(running=False, stop_asked=False)
    assert _ask(f"token={feed.token}&since=0")["ended"] is True


def test_a_worker_says_whether_it_was_stopped_or_ended_by_itself():
    from mac_core.serving.slots import Worker

    done = Trainer(TrainConfig(map="paper-6x6", t_max=8, seeds=(0,), budget=1_000, record_points=20))
    w = Worker(done).start()
    w._thread.join(30)
    assert not w.running and not w.stop_asked  # the budget reached
    long = Trainer(TrainConfig(map="paper-6x6", t_max=8, seeds=(0,), budget=10**9, record_points=20))
    w = Worker(long).start()
    w.stop()
    assert not w.running and w.stop_asked
