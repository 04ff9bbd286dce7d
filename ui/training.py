"""Session-side control of a training: the config in the URL, the session's Trainer and its Worker thread.

Each browser session owns its Trainer and Worker in `st.session_state`; a Worker stops when the session
resets, and by itself when the session has been disconnected for a few seconds (the tab was closed).
"""

from __future__ import annotations

import os
from dataclasses import fields

import streamlit as st

from mac_core import PRESETS, GridError, GridSpec
from mac_core.config import PAPER_EXPERIMENTS, ConfigError, TrainConfig, paper_config
from mac_core.trainer import Trainer, TrainingSlots, Worker

from .state import set_grid

DEFAULTS = TrainConfig()
URL_FIELDS = tuple(f.name for f in fields(TrainConfig) if f.name not in ("map", "seeds", "tau_points"))
GRID_PARAMS = ("slip", "goal_reward", "trap_reward", "stick")
SPEEDS = ("full speed", "50 it/s", "20 it/s", "10 it/s", "5 it/s", "2 it/s", "1 it/s")
"""Speed control: full speed, or a human pace (iterations per second, every one recorded and drawn)."""


def iterations_per_second(speed: str) -> float | None:
    return None if speed == SPEEDS[0] else float(speed.split()[0])


# -- the URL -----------------------------------------------------------------------------------------
def config_to_query(cfg: TrainConfig, spec: GridSpec) -> dict[str, str]:
    """The query parameters that describe `cfg` on grid `spec` (only what differs from the defaults)."""
    q = {}
    preset = next((name for name, p in PRESETS.items() if p == spec), None)
    q["map"] = preset or "/".join(spec.rows)
    if preset is None:
        base = GridSpec(rows=spec.rows)
        for k in GRID_PARAMS:
            if getattr(spec, k) != getattr(base, k):
                q[k] = repr(getattr(spec, k))
    for name in URL_FIELDS:
        value = getattr(cfg, name)
        if value != getattr(DEFAULTS, name):
            q[name] = str(value)
    if cfg.seeds != DEFAULTS.seeds:
        q["seeds"] = str(len(cfg.seeds))
    return q


def config_from_query(query: dict[str, str]) -> tuple[TrainConfig | None, GridSpec | None, str]:
    """(config, grid, notice) read from query parameters; on a bad URL: (None, None, what was wrong)."""
    if not query:
        return None, None, ""
    try:
        changes = {}
        spec = None
        if "map" in query:
            m = query["map"]
            if m in PRESETS:
                spec = PRESETS[m]
            else:
                params = {k: float(query[k]) for k in GRID_PARAMS if k in query}
                spec = GridSpec.from_text(m.replace("/", "\n"), **params)
        for name in URL_FIELDS:
            if name in query:
                kind = type(getattr(DEFAULTS, name))
                changes[name] = kind(query[name])
        if "seeds" in query:
            changes["seeds"] = tuple(range(int(query["seeds"])))
        cfg = DEFAULTS.replace(**changes, map=spec or DEFAULTS.map)
        return cfg, spec, ""
    except (ValueError, GridError, ConfigError) as e:
        return (
            None,
            None,
            f"The link's settings could not be used ({labelled(str(e))}); the defaults are shown instead.",
        )


# -- the controls ----------------------------------------------------------------------------------
CONTROL_FIELDS = (
    "method",
    "t_max",
    "mlmc_variant",
    "vanilla_rollout",
    "lr_actor",
    "lr_critic",
    "lr_reward",
    "schedule",
    "optimizer",
    "features",
    "rollout_start",
    "episode_length",
    "lr_vanilla",
    "budget",
    "record_points",
)
"""TrainConfig fields with a widget of the same key on the Train page (plus `seeds`, a count, and `speed`)."""


def _control_values(cfg: TrainConfig) -> dict:
    values = {name: getattr(cfg, name) for name in CONTROL_FIELDS}
    values["seeds"] = len(cfg.seeds)
    values["speed"] = SPEEDS[0]
    return values


def restore_controls() -> str:
    """Give the Train page's widgets their values before they are drawn; returns a notice or "".

    Streamlit forgets the state of widgets that a run does not draw, so leaving the page would lose
    them: the values are also kept under "train_saved" (see `save_controls`) and put back when missing.
    The first visit reads the link's query parameters; a paper preset from the theory page overrides all.
    """
    ss = st.session_state
    notice = ""
    if "train_saved" not in ss:
        cfg, spec, notice = config_from_query(dict(st.query_params))
        if spec is not None:
            set_grid(spec)
        ss["train_saved"] = _control_values(cfg or DEFAULTS)
    preset = ss.pop("train_preset", None)
    if isinstance(preset, str) and preset in PAPER_EXPERIMENTS:
        preset = paper_config(preset)
    if isinstance(preset, TrainConfig):
        reset()
        set_grid(preset.grid_spec())
        ss["train_saved"] = _control_values(preset)
        for key, value in ss["train_saved"].items():
            ss[key] = value
    for key, value in ss["train_saved"].items():
        if key not in ss:
            ss[key] = value
    return notice


def open_in_train(cfg: TrainConfig) -> None:
    """Switch to Train & compare with `cfg` (its grid and every control), dropping this session's runs:
    the one-click "open this experiment" of the theory, findings and lessons pages."""
    st.session_state["train_preset"] = cfg
    st.switch_page("app_pages/train.py")


def save_controls() -> None:
    """Remember the widgets' current values (call after drawing them)."""
    ss = st.session_state
    ss["train_saved"] = {key: ss[key] for key in ss["train_saved"]}


# -- the session's training ------------------------------------------------------------------------
def trainer() -> Trainer | None:
    return st.session_state.get("trainer")


def worker() -> Worker | None:
    return st.session_state.get("worker")


def is_running() -> bool:
    w = worker()
    return w is not None and w.running


def start(cfg: TrainConfig, speed: str) -> None:
    """Train: create the trainer if there is none, then (re)start its worker at `speed`."""
    pause()
    tr = _trainer_for(cfg)
    if not tr.done:
        st.session_state["worker"] = Worker(
            tr, iterations_per_second(speed), alive=_session_alive(), slots=training_slots()
        ).start()


SLOTS_ENV = "MAC_LAB_TRAINING_SLOTS"


@st.cache_resource(show_spinner=False)
def training_slots() -> TrainingSlots:
    """The server's turns on the cores, one object per server process shared by every session: at most
    $MAC_LAB_TRAINING_SLOTS trainings advance at any moment (default: the cores less one, at least 1);
    the others wait their turn, a fraction of a second, so every session's run still moves."""
    n = os.environ.get(SLOTS_ENV, "").strip()
    return TrainingSlots(int(n) if n else max(1, (os.cpu_count() or 2) - 1))


def redraw_factor() -> float:
    """How much slower than alone the live charts redraw: 1 up to two trainings per slot, then in proportion
    (every session's redraws cost the server's one Python interpreter, and the browser, time)."""
    slots = training_slots()
    return max(1.0, slots.trainings / (2 * slots.slots))


def sharing_note() -> str:
    """A note for the progress label while more trainings than slots share the server, else ""."""
    slots = training_slots()
    n = slots.trainings
    if n <= slots.slots:
        return ""
    return f", {n} trainings taking turns on {slots.slots} core{'s' if slots.slots > 1 else ''}"


def cached(name: str, key, build):
    """The value `name` (a table, a figure) built by `build()`, rebuilt only when `key` changes: a live
    chart whose data has not moved costs nothing to redraw. Kept per session, dropped on Reset."""
    cache = st.session_state.setdefault("figure_cache", {})
    hit = cache.get(name)
    if hit is None or hit[0] != key:
        hit = cache[name] = (key, build())
    return hit[1]


def records_version(tr: Trainer) -> tuple:
    """Changes whenever a run records a point (or the trainer is replaced)."""
    return (id(tr), sum(len(r.records["samples"]) for r in tr.runs))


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
    """One iteration of every run (creating the trainer if needed); pauses a running training first."""
    pause()
    _trainer_for(cfg).step()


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
    pause()
    st.session_state["trainer"] = None
    st.session_state.pop("worker_error", None)
    st.session_state.pop("fresh_run_notice", None)
    st.session_state.pop("figure_cache", None)


LABELS = {
    "method": "Methods",
    "t_max": "T_max",
    "mlmc_variant": "MLMC variant",
    "vanilla_rollout": "Vanilla rollout N",
    "lr_actor": "Actor step size α",
    "lr_critic": "Critic step size β",
    "lr_reward": "Reward-tracker step size γ",
    "schedule": "Step-size schedule",
    "optimizer": "Optimiser",
    "features": "Critic features",
    "seeds": "Seeds",
    "budget": "Sample budget per run",
    "record_points": "Record points",
    "rollout_start": "Rollouts start",
    "episode_length": "Episode length",
    "lr_vanilla": "Vanilla's step size",
}
"""What the Train page calls each TrainConfig field (its widget's label), for messages about them."""


def labelled(message: str) -> str:
    """A ConfigError message ("t_max: must be ...") with its field named as the Train page names it."""
    name, sep, rest = message.partition(": ")
    return f"{LABELS[name]}: {rest}" if sep and name in LABELS else message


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
                out.append("the grid")
        elif a != b:
            label = LABELS.get(f.name, f.name.replace("_", " "))
            out.append(f"{label} {_shown(f.name, a)} → {_shown(f.name, b)}")
    return out


# -- what the page shows of a training -------------------------------------------------------------
def stopped_runs(tr: Trainer) -> set[tuple[str, int]]:
    """(method, seed) of the runs that stopped early (diverged)."""
    return {(r.method, r.seed) for r in tr.runs if r.stop_reason}


def samples_per_run(tr: Trainer) -> int:
    """The samples every run still going has processed (all runs, if all stopped early): the x axis's unit."""
    going = [r.state.samples for r in tr.runs if not r.stop_reason] or [r.state.samples for r in tr.runs]
    return min(going)
