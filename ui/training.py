"""Session-side control of a training: the config in the URL, the session's Trainer and its Worker thread.

Each browser session owns its Trainer and Worker in `st.session_state`; a Worker stops when the session
resets, and by itself when the session has been disconnected for a few seconds (the tab was closed).
"""

from __future__ import annotations

import threading
from dataclasses import fields

import streamlit as st

from mac_core import PRESETS
from mac_core.experiments.protocols import PAPER_EXPERIMENTS, PROTOCOLS, paper_config, protocol_config
from mac_core.learning.config import FIELD_LABELS, TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.serving.limits import Limits
from mac_core.serving.links import DEFAULTS, LINK_FIELDS, config_from_query, link_notice, older_link_notice
from mac_core.serving.slots import TrainingSlots, Worker

from . import step_view
from .live_feed import LiveChart, LiveFeed
from .state import current_grid, limits, set_grid

SPEEDS = ("full speed", "50 it/s", "20 it/s", "10 it/s", "5 it/s", "2 it/s", "1 it/s")
"""Speed control: full speed, or a human pace (iterations per second, every one recorded and drawn)."""


def iterations_per_second(speed: str) -> float | None:
    return None if speed == SPEEDS[0] else float(speed.split()[0])


# -- the controls ----------------------------------------------------------------------------------
def _control_values(cfg: TrainConfig) -> dict:
    values = {name: getattr(cfg, name) for name in LINK_FIELDS}
    values["seeds"] = len(cfg.seeds)
    values["speed"] = SPEEDS[0]
    return values


def restore_controls() -> str:
    """Give the Train page's widgets their values before they are drawn; returns a notice or "".

    Streamlit forgets the state of widgets that a run does not draw, so leaving the page would lose
    them: the values are also kept under "train_saved" (see `save_controls`) and put back when missing.
    The first visit reads the link's query parameters (its notice stays until a button is pressed); a
    paper preset from the theory page overrides all.
    """
    ss = st.session_state
    lim = limits()
    if "train_saved" not in ss:
        query = dict(st.query_params)
        notes: list[str] = []  # for a link of an older version: the settings it could not carry
        cfg, spec, problems = (
            config_from_query(query, current_grid(), lim, notes=notes) if query else (lim.clamp(DEFAULTS), None, [])
        )
        carries_experiment = any(key in query for key in ("map", "seeds", *LINK_FIELDS))  # not ?projector=1
        ss["link_versions_note"] = older_link_notice(notes) if carries_experiment else ""
        if spec is not None:
            set_grid(spec)
        ss["train_saved"] = _control_values(cfg)
        ss["link_notice"] = link_notice(problems)
    preset = ss.pop("train_preset", None)
    if isinstance(preset, str) and preset in PAPER_EXPERIMENTS:
        preset = paper_config(preset)
    if isinstance(preset, TrainConfig):
        reset()
        set_grid(preset.grid_spec())
        ss["train_saved"] = _control_values(lim.clamp(preset))
        for key, value in ss["train_saved"].items():
            ss[key] = value
    for key, value in ss["train_saved"].items():
        if key not in ss:
            ss[key] = value
    return ss.get("link_notice", "")


def apply_protocol() -> None:
    """on_change of the Train page's protocol box: set the controls a protocol fixes (the paper's step size
    on the paper's grids for `paper` and `authors-code`)."""
    ss = st.session_state
    name = ss.get("protocol", "custom")
    if name not in PROTOCOLS:
        return
    spec = ss.get("grid_spec")
    base = DEFAULTS.replace(map=spec.name if spec is not None and PRESETS.get(spec.name) == spec else DEFAULTS.map)
    cfg = protocol_config(base, name)
    for key in set(PROTOCOLS[name]) | ({"lr_actor", "lr_critic", "lr_reward"} if name != "fair" else set()):
        ss[key] = getattr(cfg, key)


def open_in_train(cfg: TrainConfig, train: bool = False) -> None:
    """Switch to Train & compare with `cfg` (its grid and every control), dropping this session's runs:
    the one-click "open this experiment" of the theory, findings and lessons pages; with `train`, the
    training starts as the page opens (Home's experiments, see `autostart`)."""
    st.session_state["train_preset"] = cfg
    st.session_state["train_autostart"] = train
    st.switch_page("app_pages/train.py")


def autostart(cfg: TrainConfig | None, speed: str) -> None:
    """Start training `cfg` (the page's controls, just set from the preset) when `open_in_train` asked to."""
    if st.session_state.pop("train_autostart", False) and cfg is not None and trainer() is None:
        start(cfg, speed)


def save_controls() -> None:
    """Remember the widgets' current values (call after drawing them)."""
    ss = st.session_state
    ss["train_saved"] = {key: ss[key] for key in ss["train_saved"]}


# -- the session's training ------------------------------------------------------------------------
def trainer() -> Trainer | None:
    return st.session_state.get("trainer")


def worker() -> Worker | None:
    return st.session_state.get("worker")


def feed() -> LiveFeed | None:
    """The session's live feed (`ui.live_feed`) of its trainer (None without one): made with the trainer, dropped
    on Reset."""
    ss, tr = st.session_state, trainer()
    if tr is None:
        return None
    f = ss.get("live_feed")
    if f is None or f.trainer is not tr:
        if f is not None:
            f.drop()
        f = ss["live_feed"] = LiveFeed(tr, ss.setdefault("figure_cache", {}), training_slots)
        f.worker = worker()
    return f


def is_running() -> bool:
    w = worker()
    return w is not None and w.running


FIRST_CHUNK_WAIT = 0.1
"""Seconds a Train waits for the worker's first (small) chunk before the page is drawn, when the training has a slot
of its own (sharing, its first turn comes later: it does not wait; the readout's poller brings the numbers)."""


def start(cfg: TrainConfig, speed: str) -> None:
    """Train: create the trainer if there is none, then (re)start its worker at `speed` — unless the server
    already trains as many experiments as its host allows; then the session is told to wait (`wait_notice`)."""
    st.session_state.pop("link_notice", None)
    st.session_state.pop("link_versions_note", None)
    pause()
    slots, cap = training_slots(), limits().trainings
    if slots.trainings >= cap:
        st.session_state["wait_notice"] = (
            f"The server is training {slots.trainings} experiments, as many as it runs at once (its host sets "
            f"MACLAB_MAX_TRAININGS = {cap}). Press **Train** again in a moment: a place frees as soon as another "
            "training finishes or is paused."
        )
        return
    tr = _trainer_for(cfg)
    if not tr.done:
        w = st.session_state["worker"] = Worker(
            tr, iterations_per_second(speed), alive=_session_alive(), slots=slots
        ).start()
        feed().worker = w
        if slots.trainings <= slots.slots:  # alone on a slot: the first numbers come within moments
            w.first_chunk.wait(FIRST_CHUNK_WAIT)
        if tr.done:
            w.stop()  # finished within the wait (a small budget): the click's own run draws it finished


@st.cache_resource(show_spinner=False)
def drawing_turns() -> threading.Lock:
    """The server's turns at drawing a Train page's runs (one session's at a time): thirty clicks at once
    otherwise share the interpreter, and every page comes back at the end, after all thirty; in turns, the first
    come back first."""
    return threading.Lock()


@st.cache_resource(show_spinner=False)
def training_slots() -> TrainingSlots:
    """The server's turns on the cores, one object per server process shared by every session: at most
    $MACLAB_TRAINING_SLOTS trainings advance at any moment (default: the cores less one, at least 1);
    the others wait their turn, a fraction of a second, so every session's run still moves."""
    return TrainingSlots(Limits.from_env().slots)


def cached(name: str, key, build, min_age: float = 0.0):
    """The value `name` built by `build()`, rebuilt only when `key` changes and the value kept is at least
    `min_age` seconds old: kept in the session's figure cache (its live feed's), dropped on Reset. Only for a
    session with a trainer."""
    return feed().cached(name, key, build, min_age)[0]


CLICK_RUN = "click_run"
"""Session-state flag: set while the buttons' column runs (a click, or the whole page), unset in the page's own
timed reruns."""


EMPTY_FIGURE = "{}"
"""What a live chart not built yet shows until the feed brings its first figure: an empty plot."""


def live_figure(chart: LiveChart, min_age: float = 0.0) -> tuple[str, float]:
    """(plotly JSON, time built) of a live chart's figure for a run of the page, kept as the feed keeps figures: a
    chart whose data has not moved costs nothing to redraw, and a rerun while training reuses figures younger than
    `min_age`. A click's rerun while training builds no figure the chart already has: it sends the one kept (the
    chart shows it, or a newer one the feed brought, and draws nothing), so the click's effect costs the browser
    no chart. A chart with no figure yet is built then, unless more trainings than slots share the server: then it
    is drawn empty and the feed brings its first figure."""
    f = feed()
    if st.session_state.get(CLICK_RUN, False) and is_running():
        kept = f.figure(chart, keep_any=True)
        if kept[0] is not None:
            return kept
        if f.pace().sharing:
            return EMPTY_FIGURE, 0.0
    return f.figure(chart, min_age)


def _session_alive():
    """A callable telling whether this browser session is still connected (None outside a server)."""
    from streamlit.runtime import Runtime
    from streamlit.runtime.scriptrunner import get_script_run_ctx

    ctx = get_script_run_ctx()
    if ctx is None or not Runtime.exists():
        return None
    runtime, session_id = Runtime.instance(), ctx.session_id
    return lambda: runtime.is_active_session(session_id)


def pause() -> None:
    w = worker()
    if w is not None:
        w.stop(timeout=None)  # wait: a new worker must never share the runs with an old one
        if w.error:
            st.session_state["worker_error"] = w.error
    st.session_state["worker"] = None


def step(cfg: TrainConfig) -> None:
    """One iteration of every run (creating the trainer if needed), kept for the page to explain
    (`step_view`); pauses a running training first."""
    st.session_state.pop("link_notice", None)
    st.session_state.pop("link_versions_note", None)
    pause()
    step_view.step(_trainer_for(cfg))


def _trainer_for(cfg: TrainConfig) -> Trainer:
    """The session's trainer, created from `cfg` if there is none (J* and the first metrics take a moment)."""
    tr = trainer()
    if tr is None:
        with st.spinner("Preparing the runs: the optimum J* and the first exact metrics…"):
            tr = Trainer(cfg)
        st.session_state["trainer"] = tr
    return tr


def reset() -> None:
    """Stop the worker and drop the trainer; the next Train uses the current settings."""
    st.session_state.pop("link_notice", None)
    st.session_state.pop("link_versions_note", None)
    pause()
    st.session_state["trainer"] = None
    old = st.session_state.pop("live_feed", None)
    if old is not None:
        old.drop()
    st.session_state.pop("worker_error", None)
    st.session_state.pop("fresh_run_notice", None)
    st.session_state.pop("figure_cache", None)
    st.session_state.pop(step_view.KEY, None)  # the last Step's record (two copies of every run's state)


def labelled(message: str) -> str:
    """A ConfigError message ("t_max: must be ...") with its field named as the Train page names it."""
    name, sep, rest = message.partition(": ")
    return f"{FIELD_LABELS[name]}: {rest}" if sep and name in FIELD_LABELS else message


def _shown(name: str, value) -> str:
    if name == "seeds":
        return str(len(value))
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    return f"{value:g}" if isinstance(value, float) else str(value)


def pending_changes(active: TrainConfig, wanted: TrainConfig) -> list[str]:
    """Human-readable differences between the running config and the one the controls describe, named as the
    controls are ("T_max 16 → 32", not the field name)."""
    out = []
    for f in fields(TrainConfig):
        a, b = getattr(active, f.name), getattr(wanted, f.name)
        if f.name == "map":
            a, b = active.grid_spec(), wanted.grid_spec()
            if a != b:
                out.append(f"the grid {a.name or 'custom'} → {b.name or 'custom'}")
        elif a != b:
            label = FIELD_LABELS.get(f.name, f.name.replace("_", " "))
            out.append(f"{label} {_shown(f.name, a)} → {_shown(f.name, b)}")
    return out
