"""Per-session state shared across pages. Everything mutable lives in `st.session_state`."""

from __future__ import annotations

import pathlib
import subprocess
import sys
import threading
from dataclasses import replace

import streamlit as st

from mac_core import PRESETS, GridSpec
from mac_core.serving.limits import Limits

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
def warm_up_kernels() -> threading.Thread:
    """Once per server process, from its first page view (app_script.py calls this): a background thread makes the
    compiled training code ready before the class's first Train. It fills numba's on-disk cache in a
    separate process (compiling takes ≈ 14 s on a fresh machine and would hold this server's GIL), then
    loads the cached code into this process (≈ 0.4 s), so the first Train neither compiles nor loads."""

    def warm() -> None:
        filled = subprocess.run(
            [sys.executable, "-c", "from mac_core.learning.trainer import warmup; warmup()"],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        if filled.returncode == 0:  # else the first Train compiles, as it would without this
            from mac_core.learning.trainer import warmup

            warmup()

    thread = threading.Thread(target=warm, name="mac-lab-warmup", daemon=True)
    thread.start()
    return thread


def limits() -> Limits:
    """This server's caps (`mac_core.serving.limits`), read from the environment once per browser session."""
    if "limits" not in st.session_state:
        st.session_state["limits"] = Limits.from_env()
    return st.session_state["limits"]
