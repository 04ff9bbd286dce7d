"""Per-session state shared across pages. Everything mutable lives in `st.session_state`."""

from __future__ import annotations

import streamlit as st

from mac_core import PRESETS, GridSpec, TabularMDP

DEFAULT_PRESET = "paper-10x10"


def current_grid() -> GridSpec:
    """The grid in use in this session (the last valid one the builder produced)."""
    if "grid_spec" not in st.session_state:
        st.session_state["grid_spec"] = PRESETS[DEFAULT_PRESET]
    return st.session_state["grid_spec"]


def set_grid(spec: GridSpec) -> None:
    st.session_state["grid_spec"] = spec


@st.cache_resource(max_entries=64, show_spinner=False)
def mdp_of(spec: GridSpec) -> TabularMDP:
    """The MDP of a grid, shared read-only between sessions (GridSpec is frozen and hashable)."""
    return TabularMDP.from_grid(spec)
