"""Helpers shared by the pages: number boxes that say what they use, painting cells, reading plotly
selections, cached exact facts.

The painting and selection helpers are plain functions of their inputs (no Streamlit calls), so tests
exercise them directly; the cached wrappers key on a grid's JSON so each grid is solved once.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import streamlit as st

from mac_core import GridSpec, TabularMDP
from mac_core import glossary as G
from mac_core.experiments import mixing as mx

BRUSHES = {"wall": "#", "free": ".", "start": "S", "goal": "G", "trap": "H", "sticky": "~"}
"""Brush name -> map character (grid.CELL_KINDS)."""


# -- text that defines its symbols -----------------------------------------------------------------------
def defined(own: str | None, *texts: str, latex: bool = False) -> str | None:
    """Help text: `own` (the element's own help, if any), then the glossary's definition of every symbol
    `texts` print (mac_core.glossary), so hovering the element explains its notation."""
    found = G.help_for(*texts, own or "", latex=latex)
    return "\n\n".join(h for h in (own, found) if h) or None


def _defining(method: str, latex: bool = False):
    def draw(body, *args, where=None, **kw):
        kw["help"] = defined(kw.get("help"), str(body), latex=latex)
        return getattr(st if where is None else where, method)(body, *args, **kw)

    draw.__doc__ = f"st.{method}(body, ...) with help text defining the symbols it prints (`where`: a column)."
    return draw


md = _defining("markdown")
caption = _defining("caption")
subheader = _defining("subheader")
latex = _defining("latex", latex=True)


def metric(where, label: str, value, help: str | None = None, **kw):
    """`where.metric` with help text defining the symbols of its label and help."""
    return where.metric(label, value, help=defined(help, label), **kw)


def glossary_sidebar() -> None:
    """Every symbol of the app and its meaning, in a collapsed box of the sidebar (on every page)."""
    with st.sidebar.expander("Symbols", icon=":material/functions:"):
        st.markdown(G.glossary_markdown())


# -- number boxes -----------------------------------------------------------------------------------------
def fmt_number(x) -> str:
    """A number as a box's message writes it: whole numbers with thousands separators, else 4 digits."""
    if isinstance(x, bool) or x is None:
        return str(x)
    if float(x) == int(x) and abs(x) < 1e15:
        return f"{int(x):,}"
    return f"{x:.4g}"


def box_problem(label: str, value, low, high, kept, uses: str) -> str:
    """What a number box says when `value` cannot be used ("" when it can): the field, its range, and the
    value `kept` instead ("Seeds: 100 is outside 1 to 10; Train uses 5.")."""
    rng = f"{fmt_number(low)} to {fmt_number(high)}"
    if value is None:
        return f"{label}: the box was left empty (it takes {rng}); {uses} {fmt_number(kept)}."
    if not (low <= value <= high):
        return f"{label}: {fmt_number(value)} is outside {rng}; {uses} {fmt_number(kept)}."
    return ""


def number_box(
    label: str,
    key: str,
    low,
    high,
    *,
    step,
    help: str,
    uses,
    on_change=None,
    where=None,
    notice: bool = True,
    default=None,
):
    """A number box that never holds one value and uses another.

    Streamlit's own bounds act in the browser only: a cleared bounded box silently becomes its minimum,
    and a number past a bound stays in the box (a small red mark) while the server keeps the old value.
    So the box is drawn without bounds and clearable, and the server checks what arrives: an empty box
    or a number outside [low, high] puts the box back to the value in use and leaves a message naming
    the field, its range and that value (`box_notices`; drawn under the box unless `notice` is False).
    `uses` says who uses the value ("Train uses", "the grid keeps"; a callable is asked when the message is
    made). `on_change` runs for good values only.
    The box's value is `st.session_state[key]` (`default` when the session has none).
    """
    ss = st.session_state
    where = st if where is None else where
    good = ss.setdefault("_box_good", {})
    value = ss.get(key, default)
    if value is None or not (low <= value <= high):  # set out of range by other code: the nearest bound
        value = (
            good.get(key)
            if good.get(key) is not None and low <= good[key] <= high
            else min(max(value or low, low), high)
        )
    if key not in ss or ss[key] != value:
        ss[key] = value
    good[key] = value

    def check():
        new = ss.get(key)
        problem = box_problem(label, new, low, high, good[key], uses() if callable(uses) else uses)
        notices = ss.setdefault("_box_notice", {})
        if problem:
            ss[key] = good[key]
            notices[key] = problem
            return
        notices.pop(key, None)
        good[key] = new
        if on_change is not None:
            on_change()

    rng = f"{fmt_number(low)} to {fmt_number(high)}"
    where.number_input(label, value=None, step=step, key=key, help=help, on_change=check, placeholder=rng)
    if notice:
        box_notices(key, where=where)
    return ss[key]


def box_notices(*keys: str, where=None) -> None:
    """The messages of the number boxes `keys` whose last entry could not be used (shown once)."""
    notices = st.session_state.get("_box_notice", {})
    for key in keys:
        if notices.get(key):
            (where or st).warning(notices.pop(key), icon=":material/pin:")


def grid_caption(run_spec: GridSpec | None, pending: GridSpec) -> str:
    """The Train page's grid line: the grid of the run on screen, and apart the one the next run will use."""

    def name(g: GridSpec) -> str:
        return f"**{g.name or 'custom'}** {g.shape[0]}×{g.shape[1]}"

    if run_spec is None:
        return f"Grid: {name(pending)} (change it on the Grid builder page)"
    if run_spec == pending:
        return f"Run on screen: {name(run_spec)} (change the grid on the Grid builder page)"
    return f"Run on screen: {name(run_spec)} · pending for the next run: {name(pending)} (applies on Reset)"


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
