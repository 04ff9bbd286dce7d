"""The Train page's live feed: what the page shows of a training while it runs, served outside Streamlit's reruns.

A Streamlit rerun of a fragment costs the browser far more than the few numbers it changes (the frontend
reconciles the page's element tree at every run): a readout redrawn five times a second by reruns took a
laptop's browser most of a core. So while a run trains, the page's own poller (`ui/live_readout.js`) asks this
server's route `ROUTE` for the session's feed five times a second and gets the progress readout and any live
chart whose figure was rebuilt since its last answer; it draws the readout itself and hands each figure to its
chart (`ui/live_chart.js`), which redraws in place. No script rerun is involved while the numbers move; the
page reruns on a click, on the verdict's slower timer, and once when the run ends.

One code path: the page's own runs draw the same readout (`readout`) and the same figures (`LiveFeed.figure`,
kept in the session's figure cache) as the route serves, so a rerun draws what the feed would.

A feed is found by a random token (`LiveFeed.token`) in the server's registry (`feeds`), which holds feeds
weakly: a feed lives in its session's state and goes with it (Reset drops it; so does the end of the session).
"""

from __future__ import annotations

import math
import secrets
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import streamlit as st
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import JSONResponse

from mac_core.learning.trainer import Trainer
from mac_core.presentation import figures
from mac_core.presentation import grid_figures as gridviz
from mac_core.serving.slots import TrainingSlots, Worker
from mac_core.truth import exact

from . import live_chart as LC
from . import projector as P

ROUTE = "/live-feed"
"""The route a training page's poller asks for its feed (`feed_route`)."""

PROGRESS_PERIOD = 0.2
"""Seconds between the poller's requests (the readout's updates) while one session trains; the worker's turns
are 0.2 s."""
MAIN_CHART = "chart_J"
"""The main chart's element key: J of every run beside J*."""
CHART_PERIOD = 0.3
"""Seconds between rebuilds of the main chart's figure while one session trains (asked for at the poller's
0.2 s: about every 0.4 s)."""
DETAILS_PERIOD = 5.0
"""Seconds between rebuilds of the metrics panel's and the rollout lengths' figures while one session trains."""
GRIDS_PERIOD = 10.0
"""Seconds between rebuilds of the learners' grids at full speed while one session trains (the grids cost the
browser most to redraw)."""
VERDICT_PERIOD = 5.0
"""Seconds between the page's reruns of the verdict while one session trains (a rerun is what costs the browser)."""
WATCH_GRIDS_PERIOD = 0.5
"""Seconds between rebuilds of the learners' grids at a human pace (each iteration's rollout is drawn)."""


@dataclass(frozen=True)
class View:
    """What the page shows of its runs, set by each run of the page: projector mode, the learners' grids'
    view ("policy", "critic value", "visits") and seed, and whether the speed is a human pace."""

    projector: bool = False
    grid_view: str = "policy"
    seed: int = 0
    throttled: bool = False


@dataclass(frozen=True)
class Pace:
    """The server's load as it slows the live page: `redraw` for the readout (1 up to two trainings per slot,
    then in proportion), `charts` for the figures (1 up to one training per slot, then in proportion), so the
    server builds about as many figures a second however many sessions train."""

    redraw: float = 1.0
    charts: float = 1.0
    sharing: str = ""
    """A note for the progress label while more trainings than slots share the server, else ""."""

    @classmethod
    def of(cls, slots: TrainingSlots) -> Pace:
        n, k = slots.trainings, slots.slots
        note = f", {n} trainings taking turns on {k} core{'s' if k > 1 else ''}" if n > k else ""
        return cls(max(1.0, n / (2 * k)), max(1.0, n / k), note)

    def progress_period(self) -> float:
        """Seconds between the poller's requests: 0.2 alone, down to once a second under load."""
        return min(1.0, PROGRESS_PERIOD * self.redraw)

    def far_from(self, other: Pace) -> bool:
        """Has the load changed by more than a factor 2 since `other`?"""
        return max(abs(math.log(self.redraw / other.redraw)), abs(math.log(self.charts / other.charts))) > math.log(2)


@st.cache_resource(show_spinner=False)
def feeds() -> weakref.WeakValueDictionary:
    """The server's live feeds by token, shared by every session and the route; held weakly (a feed is its
    session's)."""
    return weakref.WeakValueDictionary()


@st.cache_resource(show_spinner=False)
def figure_turns() -> threading.RLock:
    """One live figure built at a time on this server, shared by every session and the route. Thirty sessions
    that build figures at once would share the one interpreter thirty ways, the web server's event loop with
    them, so every page's next message would wait for all thirty; in turn, a click's effect goes out at once and
    only the charts wait. Reentrant: a figure's build may read the cached table."""
    return threading.RLock()


# -- what the page shows live -----------------------------------------------------------------------------------
def samples_per_run(tr: Trainer) -> int:
    """The samples every run still going has processed (all runs, if all stopped early): the x axis's unit."""
    going = [r.state.samples for r in tr.runs if not r.stop_reason] or [r.state.samples for r in tr.runs]
    return min(going)


def readout(tr: Trainer, running: bool, projector: bool = False, sharing: str = "") -> dict:
    """The progress readout: its metrics (label, value, help) and its progress bar (fraction, text)."""
    per_run = samples_per_run(tr)
    n_methods = len(tr.config.methods)
    metrics = [
        {
            "label": "samples per run",
            "value": f"{per_run:,}",
            "help": "Environment steps that every run has taken (the x axis of the charts); "
            f"{len(tr.runs)} runs = {n_methods} method(s) × {len(tr.config.seeds)} seed(s).",
        }
    ]
    for m in tr.config.methods:
        metrics.append(
            {
                "label": P.label(f"{figures.LABELS[m]} samples/s", projector),
                "value": f"{tr.samples_per_second(m):,.0f}",
                "help": "Environment steps per second of one core (the worker trains on one), over this method's runs.",
            }
        )
    state = f" — running{sharing}" if running else (" — finished" if tr.done else " — paused")
    return {
        "metrics": metrics,
        "fraction": min(1.0, per_run / tr.budget),
        "text": f"{per_run:,} of {tr.budget:,} samples per run{state}",
    }


def _grid_figure(tr: Trainer, run, view: View):
    s, name = run.state, f"{figures.LABELS[run.method]} (seed {run.seed})"
    if view.grid_view == "critic value":
        return gridviz.value_figure(tr.mdp, tr.critic_values(s.omega), title=f"{name}: critic V_ω(s)")
    if view.grid_view == "visits":
        return gridviz.visitation_figure(tr.mdp, s.visits, title=f"{name}: state visits")
    path = list(s.last_path[: s.last_path_len]) if view.throttled else None
    return gridviz.policy_figure(
        tr.mdp,
        exact.softmax(tr.policy_logits(s.theta)),
        title=f"{name}: policy π_θ",
        path=path,
        path_name="last rollout",
    )


@dataclass(frozen=True)
class LiveChart:
    """One live chart: its element key on the page, the name its figure is cached under, what the figure is
    built from (its cache key: rebuilt when it changes), how to build it, and the period of its rebuilds while
    one session trains."""

    key: str
    name: str
    version: object
    build: Callable
    period: float


def stopped_runs(tr: Trainer) -> set[tuple[str, int]]:
    """(method, seed) of the runs that stopped early (diverged)."""
    return {(r.method, r.seed) for r in tr.runs if r.stop_reason}


def records_version(tr: Trainer) -> tuple:
    """Changes whenever a run records a point (or the trainer is replaced)."""
    return (id(tr), sum(len(r.records) for r in tr.runs))


class LiveFeed:
    """A session's live feed: its trainer and worker, what its page shows (`view`) and its figure cache (the
    session's, which the page's runs read too)."""

    def __init__(self, trainer: Trainer, cache: dict, slots: Callable[[], TrainingSlots]):
        self.trainer = trainer
        self.cache = cache
        self.slots = slots
        self.worker: Worker | None = None
        self.view = View()
        self.token = secrets.token_urlsafe(16)
        self.born = time.monotonic()
        self._lock = threading.RLock()  # a rebuild by the page and the route at once; a figure reads the table
        feeds()[self.token] = self

    def drop(self) -> None:
        """Leave the registry (Reset): the page's poller is told the feed is gone."""
        feeds().pop(self.token, None)

    @property
    def running(self) -> bool:
        return self.worker is not None and self.worker.running

    def pace(self) -> Pace:
        return Pace.of(self.slots())

    # -- the cache ---------------------------------------------------------------------------------------------
    def cached(self, name: str, key, build, min_age: float = 0.0, keep_any: bool = False, blocking: bool = True):
        """(value, time built) of the value `name` (a table, a chart's JSON) built by `build()`, rebuilt only when
        `key` changes and the value kept is at least `min_age` seconds old; `keep_any`: the value kept whatever its
        key and age, never a build ((None, 0.0) if nothing is kept); not `blocking`: no build while another is
        under way (the value kept is returned)."""
        hit = self.cache.get(name)
        if keep_any or (hit is not None and (hit[0] == key or time.monotonic() - hit[2] < min_age)):
            return (None, 0.0) if hit is None else (hit[1], hit[2])
        if not self._lock.acquire(blocking=blocking):
            return (None, 0.0) if hit is None else (hit[1], hit[2])
        try:
            hit = self.cache.get(name)
            if hit is None or (hit[0] != key and time.monotonic() - hit[2] >= min_age):
                hit = self.cache[name] = (key, build(), time.monotonic())
            return hit[1], hit[2]
        finally:
            self._lock.release()

    def table(self) -> dict:
        """The trainer's table, rebuilt for every new record (a figure drawn from it is keyed by the records'
        version, so a figure kept never stands for records it does not hold)."""
        return self.cached("table", records_version(self.trainer), self.trainer.table)[0]

    # -- the live charts ---------------------------------------------------------------------------------------
    def charts(self, pace: Pace | None = None) -> dict[str, LiveChart]:
        """The live charts of the page as it is now, by element key."""
        tr, view, pace = self.trainer, self.view, pace or self.pace()
        version, stopped = records_version(tr), stopped_runs(tr)
        columns = (
            1 if view.projector else 2
        )  # projector mode: the four panels stacked (their larger type needs the width)
        chart_period = min(10.0, CHART_PERIOD * pace.charts)
        details_period = min(30.0, DETAILS_PERIOD * pace.charts)
        grids_period = WATCH_GRIDS_PERIOD if view.throttled else min(30.0, GRIDS_PERIOD * pace.charts)
        out = [
            LiveChart(
                MAIN_CHART,
                "J",
                version,
                lambda: figures.learning_figure(self.table(), tr.j_star, j_min=tr.j_min, stopped=stopped),
                chart_period,
            ),
            LiveChart(
                "chart_metrics",
                f"metrics{columns}",
                version,
                lambda: figures.metrics_panel(self.table(), columns=columns, stopped=stopped),
                details_period,
            ),
            LiveChart(
                "chart_rollouts",
                "rollouts",
                version,
                lambda: figures.rollout_histogram({m: tr.rollout_counts(m) for m in tr.config.methods}),
                details_period,
            ),
        ]
        runs = {(r.method, r.seed): r for r in tr.runs}
        for m in tr.config.methods:
            run = runs.get((m, view.seed))
            if run is not None:
                out.append(
                    LiveChart(
                        f"grid_{m}",
                        f"grid_{m}_{view.grid_view}_{view.seed}_{view.throttled}",
                        (id(tr), run.state.t),
                        lambda run=run: _grid_figure(tr, run, view),
                        grids_period,
                    )
                )
        return {c.key: c for c in out}

    def figure(self, chart: LiveChart, min_age: float = 0.0, keep_any: bool = False, blocking: bool = True):
        """(plotly JSON, time built) of `chart`'s figure (styled for projector mode when it is on), kept as
        `cached` keeps values; not `blocking`: no build while any other figure is being built on this server."""
        projector = self.view.projector

        def made() -> str:
            with figure_turns():
                fig = chart.build()
                return LC.figure_json(figures.projector_figure(fig) if projector else fig)

        key = (chart.version, projector)
        if blocking:
            return self.cached(chart.name, key, made, min_age, keep_any)
        turns = figure_turns()
        if not turns.acquire(blocking=False):  # another session builds a figure: the one kept, no waiting
            return self.cached(chart.name, key, made, keep_any=True)
        try:
            return self.cached(chart.name, key, made, min_age, keep_any, blocking=False)
        finally:
            turns.release()

    # -- what the route answers --------------------------------------------------------------------------------
    def snapshot(self, since: float) -> dict:
        """The readout, whether the run still trains or has ended by itself (its budget reached, or an error: not
        stopped by a click of the page, whose own rerun redraws it), the poller's period, and the figures rebuilt after
        `since` (seconds on this server's monotonic clock). At most one figure is rebuilt per answer: the main
        chart when it is due, else the most overdue (longest past its period); and none while another figure is
        being built on this server (the readout never waits for a figure)."""
        tr, running, pace = self.trainer, self.running, self.pace()
        out = {
            "readout": readout(tr, running, self.view.projector, pace.sharing),
            "running": running,
            "ended": not running and not (self.worker is not None and self.worker.stop_asked),
            "period": pace.progress_period(),
            "figures": {},
        }
        if not running:
            return out
        began, built = time.monotonic(), False
        # the main chart first, then the most overdue: the chart kept longest past its period
        overdue = lambda c: (c.key == MAIN_CHART, (began - self.cache.get(c.name, (0, 0, self.born))[2]) / c.period)  # noqa: E731
        for chart in sorted(self.charts(pace).values(), key=overdue, reverse=True):
            if chart.name not in self.cache and began - self.born < chart.period:
                continue  # a chart never built (drawn empty while trainings share the server) waits one period too
            fig, stamp = self.figure(chart, min_age=chart.period, keep_any=built, blocking=False)
            built = built or stamp >= began
            if fig is not None and stamp > since:
                out["figures"][chart.key] = {"figure": fig, "stamp": stamp}
        return out


def _json(body: dict) -> JSONResponse:
    return JSONResponse(body, headers={"Cache-Control": "no-store"})


async def feed_route(request: Request) -> JSONResponse:
    """`ROUTE?token=…&since=…`: the feed's `snapshot`, or {"gone": true} for a token no feed holds (Reset, or
    the session ended)."""
    feed = feeds().get(request.query_params.get("token", ""))
    if feed is None:
        return _json({"gone": True})
    try:
        since = float(request.query_params.get("since", "0"))
    except ValueError:
        since = 0.0
    return _json(await run_in_threadpool(feed.snapshot, since if math.isfinite(since) else 0.0))
