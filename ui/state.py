"""Per-session state shared across pages. Everything mutable lives in `st.session_state`."""

from __future__ import annotations

import pathlib
import subprocess
import sys
from dataclasses import replace

import streamlit as st

from mac_core import PRESETS, GridSpec
from mac_core.limits import Limits

DEFAULT_PRESET = "paper-10x10"
ROOT = pathlib.Path(__file__).resolve().parents[1]


def current_grid() -> GridSpec:
    """The grid in use in this session (the last valid one the builder produced)."""
    if "grid_spec" not in st.session_state:
        st.session_state["grid_spec"] = PRESETS[DEFAULT_PRESET]
    return st.session_state["grid_spec"]


def set_grid(spec: GridSpec) -> None:
    """Use `spec` from now on. A grid that no longer equals the preset it is named after loses the name."""
    if spec.name in PRESETS and PRESETS[spec.name] != spec:
        spec = replace(spec, name="")
    st.session_state["grid_spec"] = spec


@st.cache_resource(show_spinner=False)
def warm_up_kernels() -> subprocess.Popen:
    """Once per server process: fill numba's on-disk cache in a separate process, so the first Train
    loads the compiled code (0.4 s) instead of compiling it (≈ 14 s on a fresh machine), and the
    compiling never holds this server's GIL."""
    return subprocess.Popen(
        [sys.executable, "-c", "from mac_core.trainer import warmup; warmup()"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def limits() -> Limits:
    """This server's caps (`mac_core.limits`), read from the environment once per browser session."""
    if "limits" not in st.session_state:
        st.session_state["limits"] = Limits.from_env()
    return st.session_state["limits"]
