"""Links that describe an experiment: a TrainConfig and its grid <-> a URL's query parameters.

`config_to_query` writes only what differs from the defaults; `config_from_query` reads every key back,
checked against the config's rules and the server's caps, and names each problem with the field's label.
Pure: no Streamlit (the Train page puts the query in the address bar and reads it back).
"""

from __future__ import annotations

import math
from dataclasses import replace

from mac_core.learning.config import FIELD_LABELS, ConfigError, TrainConfig
from mac_core.model.grid import PRESETS, GridError, GridSpec

from .limits import Limits, whole_number

DEFAULTS = TrainConfig()
GRID_PARAMS = ("slip", "goal_reward", "trap_reward", "stick")
"""The grid's parameters a link carries beside its map."""
LINK_FIELDS = (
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
"""What a link carries besides `map`, the grid parameters and `seeds`: the TrainConfig fields that have a
widget of the same key on the Train page."""
VERSION_KEY = "v"
"""The link key of the link format's version: links without it were written before `LINK_VERSION` 2."""
LINK_VERSION = 2
ADDED = {2: ("lr_vanilla", "rollout_start", "episode_length")}
"""Link fields by the link version that first carried them (a link of an older version lacks them: they take
their defaults, with a note)."""
PROJECTOR_KEY = "projector"
"""The link key of projector mode (`?projector=1`)."""
APP_KEYS = (PROJECTOR_KEY,)
"""Link keys other parts of the app read (projector mode): known, not the Train page's to report."""
NOT_IN_LINK = {
    "tau_points": "the page records τ_mix at a fixed number of points",
    **{
        name: "a learner setting the page keeps at its default (the CLI and the sweep set it)"
        for name in ("critic_radius", "nu", "sigma", "adagrad_eps")
    },
}
"""TrainConfig fields a link does not carry, and why (a link naming one is told so)."""


# -- the codec -----------------------------------------------------------------------------------------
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
    for name in LINK_FIELDS:
        value = getattr(cfg, name)
        if value != getattr(DEFAULTS, name):
            q[name] = str(value)
    if cfg.seeds != DEFAULTS.seeds:
        q["seeds"] = str(len(cfg.seeds))
    q[VERSION_KEY] = str(LINK_VERSION)
    return q


def _number(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{text!r} is not a finite number")
    return x


def _parse(name: str, text: str):
    kind = type(getattr(DEFAULTS, name))
    if kind is int:
        return whole_number(text)
    if kind is float:
        return _number(text)
    return text


def config_from_query(
    query: dict[str, str], grid: GridSpec | None = None, limits: Limits | None = None, notes: list[str] | None = None
) -> tuple[TrainConfig, GridSpec | None, list[str]]:
    """(config, grid, problems) read from a link's query parameters.

    Every key is read or reported: a value that does not parse or breaks a rule is named with the rule
    and its default is used; keys this version does not know are listed as ignored. `grid` is the grid
    the grid parameters (slip, ...) apply to when the link names no map (default: the default map);
    `limits` are the server's caps. The grid returned is None when the link changes no grid setting.
    With a `notes` list, a link of an older version (see `ADDED`) gets a note there for each field it
    could not carry: that field has its default."""
    limits = limits or Limits()
    base = limits.clamp(DEFAULTS)
    problems: list[str] = []
    query = {str(k): str(v) for k, v in query.items()}

    # the grid: a preset or a map (rows separated by '/'), then the grid parameters
    spec = None
    if "map" in query:
        m = query["map"]
        try:
            if m not in PRESETS and "/" not in m and "S" not in m and all(c.isalnum() or c in "-_" for c in m):
                raise GridError(f"unknown preset {m!r}; the presets are {', '.join(PRESETS)}")
            spec = PRESETS[m] if m in PRESETS else GridSpec.from_text(m.replace("/", "\n"), name="custom")
            limits.check_grid(spec)
        except GridError as e:
            problems.append(f"map: {e}; the grid in use is kept")
            spec = None
    params = {}
    for k in GRID_PARAMS:
        if k in query:
            try:
                value = _number(query[k])
                target = spec or grid or DEFAULTS.grid_spec()
                replace(target, **{k: value})  # validates the rule of this parameter
                params[k] = value
            except (ValueError, GridError) as e:
                problems.append(f"{_named(k, e)}; it is left as it was")
    if params:
        spec = replace(spec or grid or DEFAULTS.grid_spec(), **params)
        spec = replace(spec, name=spec.name if spec.name in PRESETS and PRESETS[spec.name] == spec else "custom")

    # the training settings, each checked alone against the config's rules and the server's caps
    changes = {}
    for name in LINK_FIELDS + ("seeds",):
        if name not in query:
            continue
        try:
            value = whole_number(query[name]) if name == "seeds" else _parse(name, query[name])
            change = {name: tuple(range(max(value, 0))) if name == "seeds" else value}
            limits.check_config(base.replace(**change))
            changes.update(change)
        except (ValueError, ConfigError) as e:
            default = len(base.seeds) if name == "seeds" else getattr(base, name)
            problems.append(f"{_named(name, e)}; the default {_fmt(default)} is used")
    try:
        cfg = base.replace(**changes, map=spec or grid or DEFAULTS.map)
    except ConfigError as e:
        name = str(e).partition(":")[0]
        problems.append(f"{_named(name, e)}; these settings together cannot run, so the defaults are used")
        cfg = base.replace(map=spec or grid or DEFAULTS.map)

    if notes is not None:
        notes.extend(older_link_notes(query))
    known = {"map", "seeds", VERSION_KEY, *GRID_PARAMS, *LINK_FIELDS, *APP_KEYS}
    for name in sorted(set(query) - known):
        if name in NOT_IN_LINK:
            problems.append(f"{name}: not set by a link ({NOT_IN_LINK[name]}); ignored")
    unknown = sorted(set(query) - known - set(NOT_IN_LINK))
    if unknown:
        problems.append(
            f"ignored {', '.join(map(repr, unknown))}: not a setting of this version of MAC Lab "
            f"(a link from an older version, or mistyped); a link carries {', '.join(sorted(known))}"
        )
    return cfg, spec, problems


def older_link_notes(query: dict[str, str]) -> list[str]:
    """One note per field a link of an older version could not carry (it takes its default)."""
    try:
        version = int(query.get(VERSION_KEY, "1"))
    except ValueError:
        version = 1
    return [
        f"{_named(name, ValueError('not in this link (written before the setting existed)'))}; "
        f"the default {_fmt(getattr(DEFAULTS, name))} is used"
        for v, names in sorted(ADDED.items())
        if v > version
        for name in names
        if name not in query
    ]


def _named(name: str, err: Exception) -> str:
    """The error's message, starting with the link's key and the control's label ("t_max (T_max): ...")."""
    msg = str(err)
    if name not in FIELD_LABELS:
        return msg if msg.startswith(name) else f"{name}: {msg}"
    rule = msg.removeprefix(f"{name}:").strip()
    return f"{name} ({FIELD_LABELS[name]}): {rule}"


def _fmt(value) -> str:
    return f"{value:,}" if isinstance(value, int) and not isinstance(value, bool) else str(value)


def _listed(head: str, items: list[str]) -> str:
    return head + "\n" + "\n".join(f"- {p}" for p in items) if items else ""


def link_notice(problems: list[str]) -> str:
    """The warning shown for a link's problems (markdown), or ""."""
    return _listed("Some of this link's settings could not be used:", problems)


def older_link_notice(notes: list[str]) -> str:
    """What the Train page says of a link that carries no version (markdown; `notes` from `config_from_query`), or ""."""
    return _listed(
        "This link carries no version: if an older MAC Lab made it, these settings did not exist then and take "
        "their defaults:",
        notes,
    )
