"""A protocol-level student: one Streamlit session driven over the websocket as the browser's frontend drives it.

Streamlit 1.68's page talks to the server over one websocket, `/_stcore/stream` (subprotocols "streamlit" and an
auth token; the server assigns the session). Like the frontend, a `Student`
- sends a `BackMsg.rerun_script` (a `ClientState`) to run the page: first with the page's name and no widget
  states, then with the page's script hash (from `new_session`), the query string the server last set
  (`page_info_changed`) and the state of every widget the page has drawn, a button's click as its
  `trigger_value` (a rerun of the fragment that drew the button, as the frontend sends it);
- keeps one timer per fragment at the interval of the last `auto_rerun` the server sent for it (restarted only
  when the interval changes, cleared by `stop_auto_rerun`), which sends a fragment rerun (`fragment_id`,
  `is_auto_rerun`) with the widgets' states;
- reads the deltas: each widget's value (what the frontend would send back), the Train page's progress readout
  (its component's data: the "samples per run" number and the progress bar's text), alerts, exception elements;
- while the readout's data says the run trains, polls the page's live feed (`ui/live_feed.py`) over HTTP at the
  period it asks, as the readout's script does (`ui/live_readout.js`): each answer's readout is a change of the
  numbers, each figure one for a chart; when an answer says the run ended by itself, sends the readout's
  "ended" trigger as a rerun of its fragment.

It parses every message and draws nothing: thirty of them cost the host a few percent of a core, so a load test
measures the server. `tests/load/test_protocol_client.py` checks it against a Chromium page on the same server.
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from dataclasses import dataclass, field

import httpx
from streamlit.proto.Alert_pb2 import Alert
from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg
from streamlit.proto.NumberInput_pb2 import NumberInput
from streamlit.proto.WidgetStates_pb2 import WidgetState
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

READOUT = "samples per run"
"""The label of the Train page's progress number."""
READOUT_COMPONENT = "mac_lab_live_readout"
"""The Train page's progress readout (`ui/live_readout.py`)."""
FIRST_POLL = 0.2
"""Seconds from the readout's drawing to its poller's first request (then the feed's period)."""
TRIGGERS = "$$STREAMLIT_INTERNAL_KEY_{}__events"
"""The widget id under which a components.v2 element's triggers go back (Streamlit 1.68: its element id and
"events"), as a JSON list of {"event", "value"}."""
WAIT_NOTICE = "MACLAB_MAX_TRAININGS"
"""Part of the notice a server at its training cap shows instead of starting a training."""


def run(coro):
    """`asyncio.run(coro)`, in a thread of its own where this thread already runs an event loop (Playwright's
    sync API leaves one running in a test process that also drove a browser)."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return asyncio.run(coro)
    out: dict = {}

    def target():
        try:
            out["value"] = asyncio.run(coro)
        except BaseException as e:  # handed to the caller
            out["error"] = e

    t = threading.Thread(target=target, name="protocol-students")
    t.start()
    t.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def widget_state(kind: str, el) -> WidgetState | None:
    """The state the frontend reports for a widget element it has just drawn (None: a widget that reports no state
    until it is used: buttons, segmented controls)."""
    ws = WidgetState(id=el.id)
    if kind == "checkbox":
        ws.bool_value = el.value if el.set_value else el.default
    elif kind in ("radio", "selectbox"):
        if el.set_value:
            ws.string_value = el.raw_value
        elif 0 <= el.default < len(el.options):
            ws.string_value = el.options[el.default]
        else:
            return None
    elif kind == "slider":  # a value the server set comes as raw_value (select_slider: the options' text)
        values = list(el.value) if el.set_value and el.value else list(el.default)
        if el.options:
            raw = list(el.raw_value) if el.set_value else []
            ws.string_array_value.data.extend(raw or [el.options[int(v)] for v in values])
        else:
            ws.double_array_value.data.extend(float(v) for v in el.raw_value) if el.set_value and el.raw_value else (
                ws.double_array_value.data.extend(values)
            )
    elif kind == "number_input":
        value = el.value if el.set_value else el.default
        if el.data_type == NumberInput.INT:
            ws.int_value = int(value)
        else:
            ws.double_value = value
    else:
        return None
    return ws


WIDGETS = ("checkbox", "radio", "selectbox", "slider", "number_input")
"""The widget elements whose state a Student reports (those of the Train page)."""


def number(text: str) -> int | None:
    text = (text or "").replace(",", "").strip()
    return int(text) if text.isdigit() else None


@dataclass
class Student:
    """One session of the page at `url`/`page`?`query`. `await start()` connects and runs the page; `click(key)`
    presses the button whose key is `key`; `close()` leaves. What it saw is in the lists below, each entry
    stamped with `time.monotonic()`."""

    url: str
    page: str = "train"
    query: str = ""
    numbers: list[tuple[float, int]] = field(default_factory=list)  # each change of the progress number
    labels: list[tuple[float, str]] = field(default_factory=list)  # each change of the progress bar's text
    alerts: list[tuple[float, int, str]] = field(default_factory=list)  # (t, Alert.Format, body) of every alert
    exceptions: list[tuple[float, str]] = field(default_factory=list)
    sent: list[tuple[float, BackMsg]] = field(default_factory=list)
    auto_reruns: dict[str, float] = field(default_factory=dict)  # fragment id -> interval the timer runs at
    auto_rerun_log: list[tuple[float, str, float]] = field(default_factory=list)  # every auto_rerun received
    figures: list[tuple[float, str]] = field(default_factory=list)  # (t, chart key) of every figure the feed sent
    polls: list[tuple[float, float]] = field(default_factory=list)  # (sent, answered) of every request to the feed
    closed_by_server: str = ""  # the close code and reason, if the server closed the websocket
    messages: int = 0
    bytes_in: int = 0

    def __post_init__(self):
        self._ws = None
        self._reader: asyncio.Task | None = None
        self._timers: dict[str, asyncio.Task] = {}
        self._widgets: dict[str, WidgetState] = {}  # widget id -> state, in the order drawn
        self._buttons: dict[str, tuple[str, str]] = {}  # button key -> (widget id, the fragment that drew it)
        self._page_hash = ""
        self._query = self.query
        self._leaving = False
        self._drawn: set[str] = set()  # widget ids drawn by the current full run
        self.finished = asyncio.Event()  # set at each script_finished
        self.connected = asyncio.Event()
        self._poller: asyncio.Task | None = None
        self._http: httpx.AsyncClient | None = None

    # -- driving it ---------------------------------------------------------------------------------
    async def start(self) -> Student:
        ws_url = self.url.replace("http://", "ws://", 1) + "/_stcore/stream"
        self._ws = await connect(
            ws_url,
            subprotocols=["streamlit", "PLACEHOLDER_AUTH_TOKEN"],
            max_size=None,
            open_timeout=60,
            ping_interval=None,
            compression=None,
        )
        self._reader = asyncio.create_task(self._read())
        await self._rerun(first=True)
        return self

    async def wait_for_button(self, key: str, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while key not in self._buttons:
            if time.monotonic() > deadline or self.closed_by_server:
                raise AssertionError(
                    f"the page drew no button {key!r} within {timeout:.0f} s ({self.closed_by_server})"
                )
            await asyncio.sleep(0.05)

    async def click(self, key: str) -> float:
        """Press the button with key `key` (as drawn by the last run); the time the message was sent."""
        await self.wait_for_button(key)
        button, fragment_id = self._buttons[key]
        return await self._rerun(trigger=button, fragment_id=fragment_id)

    async def close(self) -> None:
        self._leaving = True
        for t in self._timers.values():
            t.cancel()
        if self._poller is not None:
            self._poller.cancel()
            await asyncio.gather(self._poller, return_exceptions=True)
        if self._http is not None:
            await self._http.aclose()
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            await asyncio.gather(self._reader, return_exceptions=True)

    # -- what it reads ------------------------------------------------------------------------------
    @property
    def widget_states(self) -> dict[str, WidgetState]:
        return dict(self._widgets)

    def last_number(self) -> int | None:
        return self.numbers[-1][1] if self.numbers else None

    # -- the protocol -------------------------------------------------------------------------------
    async def _rerun(
        self,
        first: bool = False,
        trigger: str = "",
        fragment_id: str = "",
        events: tuple[str, list] | None = None,
        auto: bool = False,
    ) -> float:
        """Send a rerun request with the widgets' states (and `trigger` pressed, or a component's `events`): of the
        fragment `fragment_id` when given (as the frontend does for a widget drawn in a fragment, and for a
        fragment's timer, `auto`), else of the whole page."""
        msg = BackMsg()
        cs = msg.rerun_script
        cs.query_string = self._query
        if first:
            cs.page_name = self.page
        else:
            cs.page_script_hash = self._page_hash
            cs.widget_states.widgets.extend(self._widgets.values())
        if trigger:
            cs.widget_states.widgets.append(WidgetState(id=trigger, trigger_value=True))
        if events is not None:  # a component's triggers: a rerun of the fragment that drew it
            cs.widget_states.widgets.append(WidgetState(id=events[0], json_trigger_value=json.dumps(events[1])))
        if fragment_id:
            cs.fragment_id = fragment_id
            cs.is_auto_rerun = auto
        ci = cs.context_info
        ci.timezone, ci.timezone_offset, ci.locale = "UTC", 0, "en-US"
        ci.url, ci.is_embedded, ci.color_scheme = f"{self.url}/{self.page}", False, "light"
        now = time.monotonic()
        self.sent.append((now, msg))
        await self._ws.send(msg.SerializeToString())
        return now

    async def _timer(self, fragment_id: str, interval: float) -> None:
        """setInterval: a fragment rerun every `interval` seconds, however long the last one took."""
        t = time.monotonic()
        while True:
            t += interval
            await asyncio.sleep(max(0.0, t - time.monotonic()))
            try:
                await self._rerun(fragment_id=fragment_id, auto=True)
            except ConnectionClosed:
                return

    async def _read(self) -> None:
        try:
            async for data in self._ws:
                self.messages += 1
                self.bytes_in += len(data)
                msg = ForwardMsg()
                msg.ParseFromString(data)
                self._handle(msg, time.monotonic())
        except ConnectionClosed:
            pass
        except Exception as e:  # a fault of this client: reported as the session's error, never silent
            self.exceptions.append((time.monotonic(), f"protocol client: {type(e).__name__}: {e}"))
            await self._ws.close()
        if not self._leaving:
            rcvd = self._ws.close_rcvd
            self.closed_by_server = f"code {rcvd.code} {rcvd.reason!r}" if rcvd else "connection lost"
        for t in self._timers.values():
            t.cancel()

    def _handle(self, msg: ForwardMsg, now: float) -> None:
        kind = msg.WhichOneof("type")
        if kind == "new_session":
            self._page_hash = msg.new_session.page_script_hash
            if not msg.metadata.run.fragment_ids:  # a full run starts: as the frontend, drop every fragment timer
                self._drawn = set()
                for t in self._timers.values():
                    t.cancel()
                self._timers.clear()
                self.auto_reruns.clear()
        elif kind == "navigation":  # the page st.navigation chose (new_session names the main script)
            self._page_hash = msg.navigation.page_script_hash
            self.connected.set()
        elif kind == "page_info_changed":
            self._query = msg.page_info_changed.query_string
        elif kind == "auto_rerun":
            frag, interval = msg.auto_rerun.fragment_id, msg.auto_rerun.interval
            self.auto_rerun_log.append((now, frag, interval))
            if frag and self.auto_reruns.get(frag) != interval:
                if frag in self._timers:
                    self._timers.pop(frag).cancel()
                self.auto_reruns[frag] = interval
                self._timers[frag] = asyncio.create_task(self._timer(frag, interval))
        elif kind == "stop_auto_rerun":
            for frag in msg.stop_auto_rerun.fragment_ids:
                self.auto_reruns.pop(frag, None)
                if frag in self._timers:
                    self._timers.pop(frag).cancel()
        elif kind == "script_finished":
            if msg.script_finished == ForwardMsg.FINISHED_SUCCESSFULLY:  # as the frontend: forget widgets not drawn
                self._widgets = {k: v for k, v in self._widgets.items() if k in self._drawn}
            self.finished.set()
        elif kind == "delta" and msg.delta.WhichOneof("type") == "new_element":
            self._element(msg.delta.new_element, now, msg.delta.fragment_id)

    # -- the readout and its poller -----------------------------------------------------------------
    def _readout(self, readout: dict, now: float) -> None:
        n = number(readout["metrics"][0]["value"]) if readout["metrics"][0]["label"] == READOUT else None
        if n is not None and (not self.numbers or self.numbers[-1][1] != n):
            self.numbers.append((now, n))
        if not self.labels or self.labels[-1][1] != readout["text"]:
            self.labels.append((now, readout["text"]))

    def _readout_drawn(self, component, now: float, fragment_id: str) -> None:
        """The readout's element: its numbers, and (as its script does at every new data) its poller restarted
        while the run trains."""
        data = json.loads(component.json)
        self._readout(data["readout"], now)
        if self._poller is not None:
            self._poller.cancel()
            self._poller = None
        if data["running"]:
            self._poller = asyncio.create_task(self._poll(data, TRIGGERS.format(component.id), fragment_id))

    async def _poll(self, data: dict, events: str, fragment_id: str) -> None:
        """The readout's script: ask the feed every `period` seconds (from the last request's start), draw what it
        answers; when it says the run ended by itself, send the "ended" trigger; stop when it no longer trains."""
        if self._http is None:
            self._http = httpx.AsyncClient(timeout=60.0)
        url, since, wait = self.url + data["url"], 0.0, min(data["period"], FIRST_POLL)
        while True:
            await asyncio.sleep(wait)
            began = time.monotonic()
            try:
                answer = (await self._http.get(f"{url}&since={since!r}")).json()
            except httpx.HTTPError as e:  # as the page: try again in a while
                self.exceptions.append((time.monotonic(), f"live feed: {type(e).__name__}: {e}"))
                wait = 2.0
                continue
            now = time.monotonic()
            self.polls.append((began, now))
            if answer.get("gone"):
                return
            self._readout(answer["readout"], now)
            for key, f in answer["figures"].items():
                self.figures.append((now, key))
                since = max(since, f["stamp"])
            if not answer["running"]:
                if answer["ended"]:
                    await self._rerun(fragment_id=fragment_id, events=(events, [{"event": "ended", "value": True}]))
                return
            wait = max(0.0, answer["period"] - (time.monotonic() - began))

    def _element(self, el, now: float, fragment_id: str = "") -> None:
        kind = el.WhichOneof("type")
        if kind in WIDGETS:
            inner = getattr(el, kind)
            ws = widget_state(kind, inner)
            self._drawn.add(inner.id)
            if ws is not None:
                self._widgets[inner.id] = ws
        elif kind == "button":
            # a button drawn in a fragment reruns that fragment alone, as in the browser
            self._buttons[el.button.id.rsplit("-", 1)[-1]] = (el.button.id, fragment_id)
        elif kind == "bidi_component" and el.bidi_component.component_name == READOUT_COMPONENT:
            self._readout_drawn(el.bidi_component, now, fragment_id)
        elif kind == "alert":
            self.alerts.append((now, el.alert.format, el.alert.body))
        elif kind == "exception":
            self.exceptions.append((now, f"{el.exception.type}: {el.exception.message}"))

    # -- what the figures are made of ---------------------------------------------------------------
    def errors(self) -> list[str]:
        """Exception elements and error alerts seen (error alerts that name a setting are the page's own checks
        and count too: a load test sends only valid settings)."""
        return [e for _, e in self.exceptions] + [b for _, f, b in self.alerts if f == Alert.ERROR]

    def waited(self, since: float) -> float | None:
        """When the server's "wait, it trains as many as it runs at once" notice arrived after `since`."""
        return next((t for t, f, b in self.alerts if t >= since and WAIT_NOTICE in b), None)
