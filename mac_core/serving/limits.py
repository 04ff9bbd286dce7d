"""Caps that protect a shared host: one table (`CAPS`) and one frozen `Limits`, read from environment variables.

A host lowers a cap by setting its variable before `streamlit run app.py`, e.g.
`MACLAB_MAX_BUDGET=50000000 MACLAB_MAX_TRAININGS=4 streamlit run app.py`. Each cap has a built-in
ceiling (what the code and the memory of one session allow); a value above it is lowered to it, a value
that does not parse is ignored, and both are logged. The app reads the caps once per browser session
(`ui.state.limits`); nothing here is mutable. (Streamlit's own `.streamlit/config.toml` cannot carry
them: Streamlit warns about every option it does not know.) `caps_markdown()` writes the table for the docs.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

from mac_core.learning.config import FIELD_RANGES, MAX_BUDGET, MAX_RECORD_POINTS, MAX_SEEDS, ConfigError, TrainConfig
from mac_core.model.grid import MAX_SIZE, MAX_UPLOAD_BYTES, GridError, GridSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Cap:
    """One cap: its variable, what it bounds, and its smallest value, default and ceiling."""

    variable: str
    what: str
    low: int
    ceiling: int
    default: int | None = None
    """None: the ceiling."""
    default_text: str = ""
    """How the docs state a default that depends on the machine."""

    @property
    def value(self) -> int:
        return self.ceiling if self.default is None else self.default


CAPS = {
    "grid_side": Cap("MACLAB_MAX_GRID_SIDE", "rows or columns of a grid (builder, uploads, links)", 10, MAX_SIZE),
    "budget": Cap("MACLAB_MAX_BUDGET", "samples per run", 1_000, MAX_BUDGET),
    "seeds": Cap("MACLAB_MAX_SEEDS", "seeds per training", 1, MAX_SEEDS),
    "record_points": Cap("MACLAB_MAX_RECORD_POINTS", "record points per run", 20, MAX_RECORD_POINTS),
    "upload_kb": Cap(
        "MACLAB_MAX_UPLOAD_KB",
        "size of an uploaded map or grid, kB (Streamlit's own `server.maxUploadSize` stops uploads at 1 MB)",
        1,
        1_000,
        MAX_UPLOAD_BYTES // 1000,
    ),
    "trainings": Cap(
        "MACLAB_MAX_TRAININGS",
        "trainings at once on this server; a session over it is told to wait and press Train again",
        1,
        1_000,
        32,
    ),
    "slots": Cap(
        "MACLAB_TRAINING_SLOTS",
        "of those, how many advance at any moment (the others take turns)",
        1,
        64,
        0,
        "the cores less one, at least 1",
    ),
}
"""Every cap of a server: the one table the `Limits` defaults, the checks, the help texts and the docs read."""

TRAININGS_PER_SESSION = 1
"""A browser session owns one training at a time (a new one needs Reset); by design, not a setting."""


def _default_slots() -> int:
    return max(1, min(64, (os.cpu_count() or 2) - 1))


@dataclass(frozen=True)
class Limits:
    """The caps of this server (defaults: the built-in ceilings)."""

    grid_side: int = CAPS["grid_side"].value
    budget: int = CAPS["budget"].value
    seeds: int = CAPS["seeds"].value
    record_points: int = CAPS["record_points"].value
    upload_kb: int = CAPS["upload_kb"].value
    trainings: int = CAPS["trainings"].value
    slots: int = CAPS["slots"].value
    """0: the cores less one."""

    def __post_init__(self):
        if self.slots == 0:
            object.__setattr__(self, "slots", _default_slots())
        for f in fields(self):
            lo, hi = BOUNDS[f.name]
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"{f.name}: must be a whole number from {lo:,} to {hi:,}, got {value!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """The caps set by MACLAB_* variables of `environ` (default os.environ); bad values are logged and skipped."""
        environ = os.environ if environ is None else environ
        values = {}
        for f in fields(cls):
            var = ENV[f.name]
            text = environ.get(var)
            if text is None or not text.strip():
                continue
            lo, hi = BOUNDS[f.name]
            try:
                value = whole_number(text)
            except ValueError:
                value = None
            if value is None or value < lo:
                log.warning("%s=%r is not a whole number >= %s; using the default", var, text, lo)
                continue
            if value > hi:
                log.warning("%s=%r is above the built-in ceiling %s; using %s", var, text, hi, hi)
                value = hi
            values[f.name] = value
        return cls(**values)

    # -- checks, each naming the setting and the variable that sets the cap --------------------------
    @property
    def upload_bytes(self) -> int:
        return self.upload_kb * 1000

    def note(self, name: str) -> str:
        """ " On this server: at most N (set by MACLAB_...)." when the host lowered cap `name`, else "" (for help texts)."""
        value, ceiling = getattr(self, name), BOUNDS[name][1]
        return f" On this server: at most {value:,} (its host sets {ENV[name]})." if value < ceiling else ""

    def field_range(self, name: str) -> tuple[int, int]:
        """(smallest, largest) value of a config field on this server: `FIELD_RANGES`, lowered to this server's
        cap for the capped ones (budget, seeds, record points)."""
        lo, hi = FIELD_RANGES[name]
        return lo, min(hi, getattr(self, name)) if name in CAPS else hi

    def check_grid(self, spec: GridSpec) -> GridSpec:
        """`spec` if it fits this server's grid-size cap, else GridError."""
        n_r, n_c = spec.shape
        if max(n_r, n_c) > self.grid_side:
            raise GridError(
                f"the grid is {n_r}×{n_c}; this server allows at most {self.grid_side}×{self.grid_side} "
                f"(its host sets MACLAB_MAX_GRID_SIDE)"
            )
        return spec

    def check_config(self, cfg: TrainConfig) -> TrainConfig:
        """`cfg` if it fits this server's caps, else ConfigError naming the first field over its cap."""
        try:
            self.check_grid(cfg.grid_spec())
        except GridError as e:
            raise ConfigError(f"map: {e}") from None
        for name, value in (("budget", cfg.budget), ("seeds", len(cfg.seeds)), ("record_points", cfg.record_points)):
            cap = getattr(self, name)
            if value > cap:
                raise ConfigError(
                    f"{name}: this server allows at most {cap:,} {CAPS[name].what} (its host sets {ENV[name]}), "
                    f"got {value:,}"
                )
        return cfg

    def clamp(self, cfg: TrainConfig) -> TrainConfig:
        """`cfg` with its budget, seeds and record points lowered to this server's caps (for defaults)."""
        return cfg.replace(
            budget=min(cfg.budget, self.budget),
            seeds=cfg.seeds[: self.seeds],
            record_points=min(cfg.record_points, self.record_points),
        )


ENV = {name: cap.variable for name, cap in CAPS.items()}
"""The environment variable of each cap."""
BOUNDS = {name: (cap.low, cap.ceiling) for name, cap in CAPS.items()}
"""(smallest, largest) value of each cap."""


def caps_markdown() -> str:
    """The caps as a Markdown table (docs/serving.md holds it; a test keeps the two equal)."""
    rows = ["| variable | caps | at least | default | ceiling |", "|---|---|---|---|---|"]
    for cap in CAPS.values():
        default = cap.default_text or f"{cap.value:,}"
        rows.append(f"| `{cap.variable}` | {cap.what} | {cap.low:,} | {default} | {cap.ceiling:,} |")
    return "\n".join(rows) + "\n"


def whole_number(text: str) -> int:
    """'50000000', '50_000_000', '50,000,000' or '5e7' -> 50000000; anything else: ValueError saying what a
    whole number is (the host's MACLAB_* variables and a link's query parameters are read by this)."""
    t = text.strip().replace("_", "").replace(",", "")
    try:
        return int(t)
    except ValueError:
        pass
    try:
        x = float(t)
    except ValueError:
        raise ValueError(f"{text!r} is not a whole number") from None
    if not math.isfinite(x) or x != int(x):
        raise ValueError(f"{text!r} is not a whole number")
    return int(x)
