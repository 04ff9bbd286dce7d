"""Helpers shared by the pages: painting cells, reading plotly selections, cached exact facts.

The painting and selection helpers are plain functions of their inputs (no Streamlit calls), so tests
exercise them directly; the cached wrappers key on a grid's JSON so each grid is solved once.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import streamlit as st

from mac_core import GridSpec, TabularMDP
from mac_core.experiments import mixing as mx

BRUSHES = {"wall": "#", "free": ".", "start": "S", "goal": "G", "trap": "H", "sticky": "~"}
"""Brush name -> map character (grid.CELL_KINDS)."""


# -- painting -------------------------------------------------------------------------------------------
def paint_cells(spec: GridSpec, cells, char: str) -> GridSpec:
    """The grid with every (row, col) in `cells` set to `char`, validated once at the end (GridError if not).

    A start is unique: placing `S` moves it (the old start becomes free; with several cells, the last wins).
    """
    rows = [list(r) for r in spec.rows]
    n_r, n_c = spec.shape
    cells = [(int(r), int(c)) for r, c in cells if 0 <= int(r) < n_r and 0 <= int(c) < n_c]
    if not cells:
        return spec
    if char == "S":
        for r, row in enumerate(rows):
            for c, ch in enumerate(row):
                if ch == "S":
                    rows[r][c] = "."
        cells = cells[-1:]
    for r, c in cells:
        rows[r][c] = char
    return replace(spec, rows=tuple("".join(r) for r in rows))


def selected_cells(state) -> list[tuple[int, int]]:
    """(row, col) of each point in a plotly selection state from the grid canvas.

    `customdata = (row, col)` arrives as a list, or as {"0": row, "1": col} when plotly sent it as a typed
    array; points without it (another trace) fall back to their (x, y) = (col, row) if those are integers.
    """
    if not state:
        return []
    selection = state.get("selection", {}) if hasattr(state, "get") else {}
    out = []
    for p in selection.get("points", []) or []:
        cd = p.get("customdata")
        if isinstance(cd, dict):
            cd = [cd.get("0"), cd.get("1")]
        if not (isinstance(cd, (list, tuple)) and len(cd) >= 2):
            cd = [p.get("y"), p.get("x")]
        try:
            r, c = cd[0], cd[1]
            if float(r) != int(r) or float(c) != int(c):
                continue
            out.append((int(r), int(c)))
        except (TypeError, ValueError):
            continue
    return out


def selection_signature(spec: GridSpec, cells) -> str:
    """Identifies one click: the same cells selected on the same grid are the same event (apply it once)."""
    h = hashlib.sha1(spec.to_json().encode()).hexdigest()[:16]
    return h + ":" + ",".join(f"{r}/{c}" for r, c in cells)


class CanvasClicks:
    """Turns plotly selection states into paint operations, each selection applied once.

    Streamlit keeps a chart's selection across reruns caused by other widgets, so without this a brush
    change would repaint the last clicked cell. An empty selection (the user clicked the point again,
    deselecting it) forgets the last event, so clicking the same cell once more paints it again.
    """

    def __init__(self, store: dict, key: str = "_canvas_last"):
        self.store, self.key = store, key

    def apply(self, spec: GridSpec, state, char: str) -> GridSpec | None:
        """The painted grid for a new selection, or None if there is nothing new (may raise GridError)."""
        cells = selected_cells(state)
        if not cells:
            self.store[self.key] = None
            return None
        sig = selection_signature(spec, cells)
        if self.store.get(self.key) == sig:
            return None
        self.store[self.key] = sig
        return paint_cells(spec, cells, char)


# -- cached exact facts ---------------------------------------------------------------------------------
@st.cache_data(max_entries=64, show_spinner=False)
def grid_facts(spec_json: str) -> mx.GridFacts:
    return mx.grid_facts(GridSpec.from_json(spec_json))


@st.cache_resource(max_entries=8, show_spinner=False)
def mdp_from_json(spec_json: str) -> TabularMDP:
    """The MDP of a grid, shared read-only by all sessions (P of a 30×30 grid is 32 MB: keep few)."""
    return TabularMDP.from_grid(GridSpec.from_json(spec_json))


@st.cache_data(max_entries=256, show_spinner=False)
def sharpened_facts(spec_json: str, beta: float) -> mx.PolicyFacts:
    mdp = mdp_from_json(spec_json)
    return mx.policy_facts(mdp, mx.sharpened_policy(mdp, beta))


@st.cache_data(max_entries=128, show_spinner=False)
def sharpened_tv(spec_json: str, beta: float, t_max: int, points: int = 150) -> tuple[np.ndarray, np.ndarray]:
    from mac_core.truth import exact

    mdp = mdp_from_json(spec_json)
    return exact.tv_curve(mdp, mx.sharpened_policy(mdp, beta), t_max, points=points)


@st.cache_data(max_entries=128, show_spinner=False)
def sharpened_bias(spec_json: str, beta: float, n_max: int):
    """(N, worst-start occupancy bias) and (N, |E[mean of N rewards from S] − J|, J) of π_β."""
    mdp = mdp_from_json(spec_json)
    pi = mx.sharpened_policy(mdp, beta)
    occ = mx.occupancy_bias(mdp, pi, n_max)
    n, mean, J = mx.rollout_bias(mdp, pi, n_max)
    return occ, (n, np.abs(mean - J), J)


@st.cache_data(max_entries=256, show_spinner=False)
def slip_facts(spec_json: str, slip: float, beta: float) -> mx.PolicyFacts:
    spec = replace(GridSpec.from_json(spec_json), slip=float(slip))
    return sharpened_facts(spec.to_json(), beta)


def fmt_tau(tau: int | None) -> str:
    return f"{tau}" if tau is not None else f"> {mx.TAU_CAP} (not mixed)"
