"""Pure plotly figures of grid worlds: the map, a policy, a per-state value, visitation counts, TV curves.

Conventions shared by every figure: x is the column, y the row with row 0 at the top (as in the text
map), cells are square (`scaleanchor`), fonts are sized for a projector, and each chart has axis titles
or a title that says what is drawn. Inputs are a `GridSpec` or a `TabularMDP` built from a grid
(states are its non-wall cells, `mdp.coords[s] = (row, col)`). Nothing here imports streamlit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go

from mac_core.model.grid import ACTION_NAMES, CELL_KINDS, MOVES, GridSpec
from mac_core.model.mdp import TabularMDP

from .figures import Heatmap, Scatter, _rgba, log_ticks, new_figure

KIND_COLORS = {
    "free": "#F3F1EA",
    "wall": "#3B4252",
    "start": "#3A7BD5",
    "goal": "#2E9E4F",
    "trap": "#D1495B",
    "sticky": "#E0A526",
}
"""Fill colour of each cell kind (grid.CELL_KINDS)."""

FONT_SIZE = 16
"""Base font size of every figure (readable on a projector)."""

_KIND_CHARS = list(CELL_KINDS)  # canonical chars in table order: S G . # H ~
_KIND_CODE = {ch: i for i, ch in enumerate(_KIND_CHARS)}
_LABEL_CHARS = {"S": "S", "G": "G", "H": "H", "~": "~"}
_PATH_COLOR = "#7B2CBF"
_MUTED_ALPHA = 0.45
"""A muted cell (under a policy's arrows) is its kind's colour at this opacity over the white plot: the colour
stays itself, so projector mode maps it to the same palette colour as the plain cell (S blue, G green)."""
MARKED = {"S": "start (S)", "G": "goal (G)"}
"""The cells every learner's grid marks with a lettered badge in its kind's colour (the trace's name; no legend entry)."""


# -- inputs ---------------------------------------------------------------------------------------------
def _rows_of(grid: GridSpec | TabularMDP) -> tuple[str, ...]:
    if isinstance(grid, GridSpec):
        return grid.rows
    if getattr(grid, "grid", None) is not None:
        return grid.grid.rows
    if grid.shape is None or grid.coords is None:
        raise ValueError("this MDP has no grid layout to draw (shape/coords are None)")
    n_r, n_c = grid.shape
    cells = [["#"] * n_c for _ in range(n_r)]
    kinds = grid.kinds if grid.kinds is not None else ["."] * grid.n_states
    for (r, c), k in zip(grid.coords, kinds, strict=False):
        k = "." if k == "F" else str(k)
        cells[r][c] = k if k in CELL_KINDS else "."
    return tuple("".join(row) for row in cells)


def _coords_of(mdp: TabularMDP) -> np.ndarray:
    if mdp.coords is None:
        raise ValueError("this MDP has no grid layout to draw (coords is None)")
    return np.asarray(mdp.coords)


def _cells(path, mdp: TabularMDP | None) -> list[tuple[int, int]]:
    """A path given as (row, col) pairs or as state indices (then `mdp` maps them to cells)."""
    out = []
    for p in path:
        if isinstance(p, (tuple, list, np.ndarray)) and len(p) == 2:
            out.append((int(p[0]), int(p[1])))
        else:
            if mdp is None:
                raise ValueError("a path of state indices needs the MDP to place them")
            r, c = _coords_of(mdp)[int(p)]
            out.append((int(r), int(c)))
    return out


# -- layout ---------------------------------------------------------------------------------------------
def _cell_px(n_r: int, n_c: int, height: int) -> float:
    """Approximate pixel size of a cell for a figure of `height` (square cells, margins as in `_grid_layout`)."""
    return max(4.0, (height - 165) / max(n_r, 1))


def _axis_ticks(n: int) -> dict:
    step = 1 if n <= 12 else 5
    vals = list(range(0, n, step))
    return dict(tickmode="array", tickvals=vals, ticktext=[str(v) for v in vals])


def _grid_layout(fig: go.Figure, n_r: int, n_c: int, title: str | None, height: int, legend: bool) -> go.Figure:
    fig.update_layout(
        title=dict(text=title, x=0.0, xanchor="left", y=0.99, yanchor="top", font=dict(size=FONT_SIZE + 2))
        if title
        else None,
        height=height,
        margin=dict(l=60, r=10, t=(40 if title else 10) + (60 if legend else 0), b=55),
        font=dict(size=FONT_SIZE),
        plot_bgcolor="white",
        dragmode=False,
        hovermode="closest",
        showlegend=legend,
        legend=dict(orientation="h", yanchor="bottom", y=1.0, xanchor="left", x=0.0, font=dict(size=FONT_SIZE - 2)),
    )
    fig.update_xaxes(
        title_text="column",
        range=[-0.5, n_c - 0.5],
        showgrid=False,
        zeroline=False,
        fixedrange=True,
        constrain="domain",
        **_axis_ticks(n_c),
    )
    fig.update_yaxes(
        title_text="row",
        range=[n_r - 0.5, -0.5],  # row 0 on top, like the text map
        showgrid=False,
        zeroline=False,
        fixedrange=True,
        scaleanchor="x",
        scaleratio=1,
        constrain="domain",
        **_axis_ticks(n_r),
    )
    return fig


def _kind_heatmap(rows: tuple[str, ...], muted: bool = False, labels: bool = True) -> go.Heatmap:
    n_r, n_c = len(rows), len(rows[0])
    z = np.array([[_KIND_CODE[ch] for ch in row] for row in rows])
    n = len(_KIND_CHARS)
    scale = []
    for i, ch in enumerate(_KIND_CHARS):
        color = KIND_COLORS[CELL_KINDS[ch]]
        if muted and ch != "#":
            color = _rgba(color, _MUTED_ALPHA)
        scale += [[i / n, color], [(i + 1) / n, color]]
    text = [[_LABEL_CHARS.get(ch, "") for ch in row] for row in rows] if labels else None
    size = FONT_SIZE if max(n_r, n_c) <= 15 else FONT_SIZE - 4
    return Heatmap(
        z=z,
        x=np.arange(n_c),
        y=np.arange(n_r),
        zmin=-0.5,
        zmax=n - 0.5,
        colorscale=scale,
        showscale=False,
        xgap=1,
        ygap=1,
        text=text,
        texttemplate="%{text}" if labels else None,
        textfont=dict(size=size, color="white"),
        hoverinfo="skip",
        name="cells",
    )


def _legend_traces() -> list[go.Scatter]:
    """One legend entry per cell kind (the colour key); the traces draw nothing."""
    out = []
    for ch, kind in CELL_KINDS.items():
        shown = "." if ch == "." else ch
        out.append(
            Scatter(
                x=[None],
                y=[None],
                mode="markers",
                marker=dict(symbol="square", size=16, color=KIND_COLORS[kind], line=dict(color="#888", width=1)),
                name=f"{kind} ({shown})",
                hoverinfo="skip",
                showlegend=True,
            )
        )
    return out


def marked_cells(rows: tuple[str, ...]) -> dict[str, list[tuple[int, int]]]:
    """(row, col) of every start and goal cell: {"S": [...], "G": [...]}."""
    return {ch: [(r, c) for r, row in enumerate(rows) for c, k in enumerate(row) if k == ch] for ch in MARKED}


def badge_traces(rows: tuple[str, ...], height: int) -> list[go.Scatter]:
    """A lettered square in the top-left corner of each S and G cell, filled with its kind's colour (S blue,
    G green; in projector mode their Okabe–Ito counterparts). It sits over any fill (a
    value's colour scale, a policy's muted cells) and clear of the arrows, which grow from the cell's centre."""
    n_r, n_c = len(rows), len(rows[0])
    cell = _cell_px(n_r, n_c, height)
    size = max(0.42 * cell, min(cell, 18.0))  # at least 18 px (its letter legible), at most a small grid's cell
    off = 0.27 if size <= 0.6 * cell else 0.0  # in the corner where it leaves room, else over the whole cell
    out = []
    for ch, cells in marked_cells(rows).items():
        if not cells:
            continue
        out.append(
            Scatter(
                x=[c - off for _, c in cells],
                y=[r - off for r, _ in cells],
                mode="markers+text" if size >= 16 else "markers",
                marker=dict(
                    symbol="square", size=size, color=KIND_COLORS[CELL_KINDS[ch]], line=dict(color="white", width=1)
                ),
                text=[f"<b>{ch}</b>"] * len(cells),
                textposition="middle center",
                textfont=dict(size=max(10.0, 0.6 * size), color="white"),
                name=MARKED[ch],
                hoverinfo="skip",
                showlegend=False,  # the letter says it (a legend row more would crowd the title)
            )
        )
    return out


def path_trace(cells: Sequence[tuple[int, int]], name: str = "shortest path", color: str = _PATH_COLOR) -> go.Scatter:
    """A line through the centres of `cells` (row, col), with a marker at each end."""
    cells = list(cells)
    ys = [r for r, _ in cells]
    xs = [c for _, c in cells]
    sizes = [10] + [0] * max(0, len(cells) - 2) + ([10] if len(cells) > 1 else [])
    return Scatter(
        x=xs,
        y=ys,
        mode="lines+markers",
        line=dict(color=color, width=4),
        marker=dict(size=sizes, color=color),
        name=name,
        hoverinfo="skip",
        opacity=0.85,
    )


# -- figures --------------------------------------------------------------------------------------------
def grid_figure(
    grid: GridSpec | TabularMDP,
    *,
    title: str | None = None,
    path: Sequence | None = None,
    clickable: bool = True,
    legend: bool = True,
    height: int = 520,
) -> go.Figure:
    """The map: cells coloured by kind (with a colour key), S/G/H/~ written in their cells.

    With `clickable`, an invisible scatter point sits on every cell centre with `customdata = (row, col)`,
    so `st.plotly_chart(..., on_select="rerun", selection_mode="points")` reports clicked cells; the
    hover distance is unlimited, so a click anywhere in a cell selects that cell's centre (the nearest).
    `path` (cells or state indices) is drawn as a line on top.
    """
    rows = _rows_of(grid)
    n_r, n_c = len(rows), len(rows[0])
    fig = new_figure()
    fig.add_trace(_kind_heatmap(rows))
    if legend:
        for t in _legend_traces():
            fig.add_trace(t)
    if path:
        fig.add_trace(path_trace(_cells(path, grid if isinstance(grid, TabularMDP) else None)))
    if clickable:
        rr, cc = np.meshgrid(np.arange(n_r), np.arange(n_c), indexing="ij")
        rr, cc = rr.ravel(), cc.ravel()
        kinds = [CELL_KINDS[rows[r][c]] for r, c in zip(rr, cc, strict=True)]
        fig.add_trace(
            Scatter(
                x=cc,
                y=rr,
                mode="markers",
                marker=dict(symbol="square", size=_cell_px(n_r, n_c, height), color="#000000", opacity=0.0),
                selected=dict(marker=dict(opacity=0.0)),
                unselected=dict(marker=dict(opacity=0.0)),
                customdata=np.stack([rr, cc], axis=1).tolist(),  # plain lists reach the browser as arrays
                text=kinds,
                hovertemplate="row %{customdata[0]}, column %{customdata[1]}: %{text}<extra></extra>",
                name="cells (click to paint)",
                showlegend=False,
            )
        )
        fig.update_layout(hoverdistance=-1, clickmode="event+select")
    return _grid_layout(fig, n_r, n_c, title, height, legend)


def policy_figure(
    mdp: TabularMDP,
    pi: np.ndarray,
    title: str = "Policy π(a|s)",
    path: Sequence | None = None,
    height: int = 520,
    path_name: str = "shortest path",
) -> go.Figure:
    """One arrow per move action in each state, its length and head ∝ π(a|s); `stay` is a dot ∝ π(stay|s).

    Arrows below 3% are not drawn. Hovering a cell lists its five probabilities.
    """
    pi = np.asarray(pi, dtype=np.float64)
    rows = _rows_of(mdp)
    n_r, n_c = len(rows), len(rows[0])
    coords = _coords_of(mdp)
    fig = new_figure()
    fig.add_trace(_kind_heatmap(rows, muted=True, labels=False))
    seg_x, seg_y, tip_x, tip_y, tip_sym, tip_size = [], [], [], [], [], []
    symbols = {1: "triangle-up", 2: "triangle-down", 3: "triangle-left", 4: "triangle-right"}
    cell = _cell_px(n_r, n_c, height)
    show = mdp.reachable.copy()
    if mdp.kinds is not None:
        show &= np.asarray(mdp.kinds) != "G"
    for s in np.flatnonzero(show):
        r, c = coords[s]
        for a in range(1, min(5, pi.shape[1])):
            p = pi[s, a]
            if p < 0.03:
                continue
            dr, dc = MOVES[a]
            length = 0.42 * p
            x1, y1 = c + dc * length, r + dr * length
            seg_x += [c, x1, None]
            seg_y += [r, y1, None]
            tip_x.append(x1)
            tip_y.append(y1)
            tip_sym.append(symbols[a])
            tip_size.append(max(4.0, 0.35 * cell * np.sqrt(p)))
    fig.add_trace(
        Scatter(x=seg_x, y=seg_y, mode="lines", line=dict(color="#1D3557", width=2), hoverinfo="skip", showlegend=False)
    )
    fig.add_trace(
        Scatter(
            x=tip_x,
            y=tip_y,
            mode="markers",
            marker=dict(symbol=tip_sym, size=tip_size, color="#1D3557"),
            hoverinfo="skip",
            name="move (length ∝ probability)",
        )
    )
    idx = np.flatnonzero(show)
    stay = pi[idx, 0]
    fig.add_trace(
        Scatter(
            x=coords[idx, 1],
            y=coords[idx, 0],
            mode="markers",
            marker=dict(
                symbol="circle-open",
                size=np.maximum(2.0, 0.8 * cell * np.sqrt(stay)),
                color="#E63946",
                line=dict(width=2),
            ),
            customdata=pi[idx, : len(ACTION_NAMES)],
            hovertemplate="row %{y}, column %{x}<br>"
            + "<br>".join(f"{name}: %{{customdata[{i}]:.2f}}" for i, name in enumerate(ACTION_NAMES))
            + "<extra></extra>",
            name="stay (size ∝ probability)",
        )
    )
    fig.add_traces(badge_traces(rows, height))
    if path:
        fig.add_trace(path_trace(_cells(path, mdp), name=path_name))
    fig.update_layout(hoverdistance=-1)
    return _grid_layout(fig, n_r, n_c, title, height, legend=bool(path))


def value_figure(
    mdp: TabularMDP,
    V: np.ndarray,
    title: str = "Differential value V(s)",
    colorbar_title: str = "V(s)",
    height: int = 520,
    path: Sequence | None = None,
) -> go.Figure:
    """A heatmap of one number per state; walls dark, cells the chain never visits blank.

    A quantity with both signs uses a diverging scale centred on 0.
    """
    V = np.asarray(V, dtype=np.float64)
    rows = _rows_of(mdp)
    n_r, n_c = len(rows), len(rows[0])
    coords = _coords_of(mdp)
    z = np.full((n_r, n_c), np.nan)
    vis = mdp.reachable
    z[coords[vis, 0], coords[vis, 1]] = V[vis]
    walls = np.array([[1.0 if ch == "#" else np.nan for ch in row] for row in rows])
    finite = z[np.isfinite(z)]
    diverging = finite.size > 0 and finite.min() < 0 < finite.max()
    fig = new_figure()
    fig.add_trace(
        Heatmap(
            z=walls,
            x=np.arange(n_c),
            y=np.arange(n_r),
            colorscale=[[0, KIND_COLORS["wall"]], [1, KIND_COLORS["wall"]]],
            showscale=False,
            hoverinfo="skip",
            xgap=1,
            ygap=1,
        )
    )
    kw = dict(colorscale="RdBu", zmid=0.0) if diverging else dict(colorscale="Viridis")
    fig.add_trace(
        Heatmap(
            z=z,
            x=np.arange(n_c),
            y=np.arange(n_r),
            xgap=1,
            ygap=1,
            colorbar=dict(title=dict(text=colorbar_title, side="right"), thickness=18),
            hovertemplate="row %{y}, column %{x}<br>" + colorbar_title + " = %{z:.4g}<extra></extra>",
            **kw,
        )
    )
    fig.add_traces(badge_traces(rows, height))
    if path:
        fig.add_trace(path_trace(_cells(path, mdp)))
    return _grid_layout(fig, n_r, n_c, title, height, legend=bool(path))


def visitation_figure(
    mdp: TabularMDP, counts: np.ndarray, title: str = "Where the agent has been", height: int = 520
) -> go.Figure:
    """Share of visits per state (counts / total) as a heatmap, on a log colour scale if it spans decades."""
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum()
    share = counts / total if total > 0 else counts
    positive = share[share > 0]
    if positive.size and positive.max() / positive.min() > 100:
        with np.errstate(divide="ignore"):
            logv = np.where(share > 0, np.log10(np.where(share > 0, share, 1.0)), np.nan)
        fig = value_figure(mdp, logv, title=title, colorbar_title="log₁₀ share of visits", height=height)
    else:
        fig = value_figure(mdp, share, title=title, colorbar_title="share of visits", height=height)
    return fig


def tv_figure(
    curves: Sequence[tuple[str, np.ndarray, np.ndarray]] | dict,
    eps: float = 0.25,
    taus: dict | None = None,
    title: str = "Distance to stationarity",
    log_x: bool = False,
    height: int = 380,
) -> go.Figure:
    """max_s ‖P^t(s,·) − d‖_TV against t, one line per (label, t, tv); a dashed line at ε and, if `taus`
    gives {label: τ}, a dotted marker where each curve crosses it (τ_mix(ε))."""
    if isinstance(curves, dict):
        curves = [(k, *v) for k, v in curves.items()]
    fig = new_figure()
    palette = _palette(len(curves))
    for (label, t, tv), color in zip(curves, palette, strict=True):
        t = np.asarray(t, dtype=float)
        fig.add_trace(
            Scatter(x=np.maximum(t, 1) if log_x else t, y=tv, mode="lines", name=label, line=dict(color=color, width=3))
        )
        tau = (taus or {}).get(label)
        if tau:
            fig.add_trace(
                Scatter(
                    x=[tau],
                    y=[eps],
                    mode="markers",
                    marker=dict(size=12, color=color, symbol="diamond", line=dict(color="white", width=1)),
                    name=f"τ_mix = {tau}",
                    showlegend=False,
                    hovertemplate=f"{label}: τ_mix = {tau}<extra></extra>",
                )
            )
    fig.add_hline(
        y=eps,
        line=dict(color="#555", dash="dash"),
        annotation_text=f"ε = {eps:g}",
        annotation_position="top right",
    )
    _line_layout(fig, title, "t (steps)", "max over s of ‖Pᵗ(s,·) − d‖_TV", height, log_x=log_x)
    fig.update_yaxes(range=[0, 1.02])
    return fig


def line_figure(
    series: Sequence[tuple[str, np.ndarray, np.ndarray]],
    title: str,
    xtitle: str,
    ytitle: str,
    log_x: bool = False,
    log_y: bool = False,
    height: int = 380,
    dashes: Sequence[str | None] | None = None,
    markers: bool = False,
) -> go.Figure:
    """A plain labelled line chart, one line per (label, x, y)."""
    fig = new_figure()
    palette = _palette(len(series))
    for i, ((label, x, y), color) in enumerate(zip(series, palette, strict=True)):
        dash = dashes[i] if dashes else None
        fig.add_trace(
            Scatter(
                x=x,
                y=y,
                mode="lines+markers" if markers else "lines",
                name=label,
                line=dict(color=color, width=3, dash=dash),
                marker=dict(size=8),
            )
        )
    return _line_layout(fig, title, xtitle, ytitle, height, log_x=log_x, log_y=log_y)


def _line_layout(fig, title, xtitle, ytitle, height, log_x=False, log_y=False):
    fig.update_layout(
        title=dict(text=title, x=0.0, xanchor="left", y=0.98, yanchor="top", font=dict(size=FONT_SIZE + 2)),
        height=height,
        margin=dict(l=70, r=20, t=95, b=60),
        font=dict(size=FONT_SIZE),
        legend=dict(orientation="h", yanchor="bottom", y=1.02, xanchor="left", x=0.0, font=dict(size=FONT_SIZE - 3)),
        hovermode="x unified",
    )
    # on log axes, a few ticks each labelled in full (decades alone leave a narrow range with one tick)
    fig.update_xaxes(title_text=xtitle, type="log" if log_x else "linear", **(_log_ticks(fig, "x") if log_x else {}))
    fig.update_yaxes(title_text=ytitle, type="log" if log_y else "linear", **(_log_ticks(fig, "y") if log_y else {}))
    return fig


def _log_ticks(fig, axis: str) -> dict:
    values = [np.asarray(getattr(t, axis), dtype=float).ravel() for t in fig.data if getattr(t, axis) is not None]
    return log_ticks(np.concatenate(values)) if values else {}


def _palette(n: int) -> list[str]:
    # Okabe-Ito, colour-blind safe
    base = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
    return [base[i % len(base)] for i in range(n)]
