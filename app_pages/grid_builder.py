"""Grid builder: pick a preset or a size, paint cells, edit the map as text; live exact facts."""

from __future__ import annotations

from dataclasses import replace

import streamlit as st

from mac_core import PRESETS, GridError, GridSpec
from mac_core.field_help import field_docs
from mac_core.model.grid import CELL_KINDS, PARAM_RANGES, empty_grid
from mac_core.presentation import grid_figures as gv
from ui import projector as P
from ui import widgets as W
from ui.state import current_grid, limits, set_grid

CUSTOM = "(custom)"
PARAMS = ("slip", "goal_reward", "trap_reward", "stick")
DOCS = field_docs(GridSpec)
ss = st.session_state
LABELS = {  # the setting each error message starts with (a bare string here would be drawn: Streamlit magic)
    "size": "Rows and columns",
    "params": "Dynamics and rewards",
    "text": "Map as text",
    "canvas": "Brush",
    "upload": "Upload",
}


# -- keeping the widgets and the grid in sync (callbacks run before the page draws) ---------------------
def _sync_widgets(spec: GridSpec) -> None:
    ss["map_text"] = spec.to_text()
    for k in PARAMS:
        ss[k] = float(getattr(spec, k))
    ss["preset"] = spec.name if spec.name in PRESETS and PRESETS[spec.name] == spec else CUSTOM
    ss["n_rows"], ss["n_cols"] = spec.shape


def _use(spec: GridSpec) -> None:
    set_grid(spec)
    _sync_widgets(spec)
    ss["builder_error"] = None


def _fail(where: str, err: Exception) -> None:
    ss["builder_error"] = (where, f"{LABELS[where]}: {err}")


def _on_preset() -> None:
    name = ss["preset"]
    if name in PRESETS:
        try:
            _use(limits().check_grid(PRESETS[name]))
        except GridError as e:
            _fail("size", e)


def _on_new_empty() -> None:
    spec = current_grid()
    try:
        base = limits().check_grid(empty_grid(int(ss["n_rows"]), int(ss["n_cols"])))
        _use(replace(base, **{k: getattr(spec, k) for k in PARAMS}))
    except GridError as e:
        _fail("size", e)


def _on_text() -> None:
    spec = current_grid()
    try:
        new = GridSpec.from_text(ss["map_text"], **{k: getattr(spec, k) for k in PARAMS}, name="custom")
        limits().check_grid(new)
    except GridError as e:
        _fail("text", e)  # the text area keeps what was typed; the last valid grid stays in use
        return
    if new != spec:
        _use(new)
    else:
        ss["builder_error"] = None


def _on_params() -> None:
    spec = current_grid()
    try:
        new = replace(spec, **{k: float(ss[k]) for k in PARAMS})
    except GridError as e:
        _fail("params", e)
        return
    set_grid(new)
    ss["preset"] = new.name if new.name in PRESETS and PRESETS[new.name] == new else CUSTOM
    ss["builder_error"] = None


def _on_canvas() -> None:
    spec = current_grid()
    try:
        new = W.CanvasClicks(ss).apply(spec, ss.get("grid_canvas"), W.BRUSHES[ss.get("brush", "wall")])
    except GridError as e:
        _fail("canvas", e)
        return
    if new is not None and new != spec:
        _use(replace(new, name="custom"))


def _on_upload() -> None:
    f = ss.get("upload")
    if f is None:
        return
    spec = current_grid()
    try:
        lim = limits()
        new = GridSpec.from_upload(f.name, f.getvalue(), lim.upload_bytes, **{k: getattr(spec, k) for k in PARAMS})
        lim.check_grid(new)
    except GridError as e:
        _fail("upload", GridError(f"could not use {f.name!r}: {e}"))
        return
    _use(new)


def _error(where: str) -> None:
    err = ss.get("builder_error")
    if err and err[0] == where:
        st.error(err[1], icon="⚠️")


# -- the page --------------------------------------------------------------------------------------------
spec = current_grid()
if any(k not in ss for k in ("map_text", "preset", "n_rows", "n_cols", *PARAMS)):
    _sync_widgets(spec)

st.title("Grid builder")
W.caption(
    "Build the grid world every other page uses. Click cells to paint them, or edit the map as text — "
    "both stay in sync. An invalid edit is explained in red and the last valid grid stays in use."
)

left, right = st.columns([3, 2], gap="large")

with right:
    st.selectbox(
        "Preset",
        [CUSTOM, *PRESETS],
        key="preset",
        on_change=_on_preset,
        help="The paper's experiments are paper-6x6 and paper-10x10. '(custom)' is whatever you have built.",
    )
    c1, c2, c3 = st.columns([1, 1, 1.3], vertical_alignment="bottom")
    side = limits().grid_side
    for col, (key, label) in zip((c1, c2), (("n_rows", "Rows"), ("n_cols", "Columns")), strict=True):
        W.number_box(
            label, key, 1, side, step=1, help=f"1 to {side} {label.lower()}.", uses="the box keeps", where=col,
            notice=False,
        )  # fmt: skip
    c3.button("New empty grid", on_click=_on_new_empty, help="An open grid of this size, S top-left, G bottom-right.")
    W.box_notices("n_rows", "n_cols")
    _error("size")

    W.md("**Dynamics and rewards**")
    p1, p2 = st.columns(2)
    p1.slider("Slip probability", 0.0, 1.0, step=0.01, key="slip", on_change=_on_params, help=DOCS.get("slip"))
    p2.slider(
        "Stick probability (~ cells)", 0.0, 0.99, step=0.01, key="stick", on_change=_on_params, help=DOCS.get("stick")
    )
    p3, p4 = st.columns(2)
    for col, (key, label) in zip(
        (p3, p4), (("goal_reward", "Goal reward"), ("trap_reward", "Trap reward")), strict=True
    ):
        W.number_box(
            label, key, *PARAM_RANGES[key], step=0.5, help=DOCS.get(key), uses="the grid keeps", where=col,
            on_change=_on_params, notice=False,
        )  # fmt: skip
    W.box_notices("goal_reward", "trap_reward")
    _error("params")

    legend = ", ".join(f"`{ch}` {kind}" for ch, kind in CELL_KINDS.items())
    st.text_area(
        "Map as text (one row a line)",
        key="map_text",
        height=min(60 + 22 * spec.shape[0], 420),
        on_change=_on_text,
        help=f"Characters: {legend} (FrozenLake's `F` reads as free). Exactly one start; one goal or several "
        f"(each one pays the goal reward and sends the agent back to S); at most {side}×{side}. Rows and columns "
        "count from 0, as on the grid's axes. Press Ctrl+Enter or click outside to apply.",
    )
    _error("text")
    n_goals = len(spec.find("G"))
    if n_goals > 1:
        st.info(
            f"This map has {n_goals} goals: several are allowed. Landing on any of them earns the goal reward "
            "and sends the agent back to S; J* is the best over all of them, the shortest path goes to the nearest.",
            icon="ℹ️",
        )

    d1, d2 = st.columns(2)
    fname = (spec.name or "grid").replace(" ", "_")
    d1.download_button("⬇ Map (.txt)", spec.to_text() + "\n", f"{fname}.txt", "text/plain", on_click="ignore")
    d2.download_button("⬇ Grid (.json)", spec.to_json(), f"{fname}.json", "application/json", on_click="ignore")
    st.file_uploader(
        "Upload a map (.txt) or a grid (.json)",
        type=["txt", "json"],
        key="upload",
        on_change=_on_upload,
        help="A .txt map keeps the current slip and rewards; a .json grid (as downloaded here) carries its own. "
        f"At most {limits().upload_kb} kB; read as text, never run.",
    )
    _error("upload")

with left:
    st.radio(
        "Brush",
        list(W.BRUSHES),
        format_func=lambda b: f"{b} ({W.BRUSHES[b]})",
        key="brush",
        horizontal=True,
        help="Click a cell to paint it. Placing a start moves the start (there is exactly one).",
    )
    _error("canvas")
    show_path = st.toggle("Show a shortest path", value=False, key="show_path")
    from mac_core.experiments.mixing import shortest_path_cells

    n_r, n_c = spec.shape
    fig = gv.grid_figure(
        spec,
        title=f"{spec.name or 'custom'} — {n_r}×{n_c}, slip {spec.slip:g}",
        path=shortest_path_cells(spec) if show_path else None,
        height=620,
    )
    st.plotly_chart(
        P.styled(fig),
        key="grid_canvas",
        on_select=_on_canvas,
        selection_mode="points",
        config={"displayModeBar": False},
    )

W.subheader("Live facts (exact, uniform random policy unless stated)")
with st.spinner("Solving the grid exactly…"):
    facts = W.grid_facts(spec.to_json())
m = st.columns(5)
W.metric(m[0], "States", facts.n_states, help=f"Non-wall cells; {facts.n_reachable} are reachable from S.")
W.metric(m[1], "Shortest path S→G", f"{facts.shortest_path} steps", help="Fewest moves avoiding walls and traps.")
W.metric(m[2], "J* (optimal)", f"{facts.J_star:.4g}", help="Best long-run average reward (relative value iteration).")
W.metric(m[3], "J (uniform)", f"{facts.J_uniform:.3g}", help="Average reward of the uniform random policy.")
tau = facts.tau_uniform
if not facts.mixing_computed:
    W.metric(
        m[4],
        "τ_mix (uniform)",
        "skipped",
        help=f"Left out above {W.mx.TAU_MAX_STATES:,} reachable states: the mixing time takes dense matrix "
        "powers, over a minute on a 60×60 grid.",
    )
    W.caption(
        f"This grid has {facts.n_reachable:,} reachable states: the mixing time and the total-variation curve "
        f"are computed up to {W.mx.TAU_MAX_STATES:,} (a 30×30 grid), so they are left out here. Training "
        "records every other exact metric."
    )
else:
    W.metric(
        m[4],
        "τ_mix (uniform)",
        f"{tau} steps" if tau is not None else "not mixed",
        help="Smallest t with max_s ‖Pᵗ(s,·) − d‖_TV ≤ 1/4 for the uniform policy"
        + ("" if tau is not None else f" — not reached by t = {W.mx.TAU_CAP}"),
    )
    st.plotly_chart(
        P.styled(
            gv.tv_figure(
                [("uniform policy", facts.tv_t, facts.tv)],
                taus={"uniform policy": tau},
                title="How fast the uniform policy's chain forgets where it started",
            )
        ),
        key="builder_tv",
    )
    W.caption(
        "The curve is the worst-case (over start states) total-variation distance between the law of the state "
        "after t steps and the stationary distribution d. Where it crosses ε = 1/4 is the mixing time τ_mix. "
        "The Mixing explorer shows how it changes as the policy sharpens."
    )
