"""Per-session state shared across pages. Everything mutable lives in `st.session_state`."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import streamlit as st

from mac_core import PRESETS, GridSpec
from mac_core.trainer import warmup

DEFAULT_PRESET = "paper-10x10"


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
    """Once per server process: compile the numba code in the background while the first visitor reads,
    so the first Train does not wait for it (≈ 14 s on a fresh machine)."""

    def compile_after_first_render():
        time.sleep(2.0)  # let the first page reach the browser before compiling competes with it
        warmup()

    thread = threading.Thread(target=compile_after_first_render, name="mac-lab-warmup", daemon=True)
    thread.start()
    return thread
