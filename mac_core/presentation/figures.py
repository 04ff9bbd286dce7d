"""Pure functions: recorded training metrics -> plotly Figures (used by the Train page and the CLI).

Every curve is the mean over seeds with a 95% band (Student t, n − 1 degrees of freedom, clipped to the values
the metric can take), drawn against samples per run over the sample counts every seed has reached, with MAC
and vanilla AC in fixed colours.
"""

from __future__ import annotations

import functools
import math
import re
import textwrap

import numpy as np
import plotly.graph_objects as go

from mac_core.experiments.stats import band_edges, half_widths
from mac_core.learning.config import METHOD_LABELS as LABELS
from mac_core.truth.recorder import TAU_MAX_STATES

COLORS = {"mac": "#D55E00", "vanilla": "#0072B2"}
"""Fixed colours: MAC vermillion, vanilla AC blue (colour-blind safe)."""


Scatter = functools.partial(go.Scatter, _validate=False)
Bar = functools.partial(go.Bar, _validate=False)
Heatmap = functools.partial(go.Heatmap, _validate=False)
"""The traces every builder here makes, without plotly's validation: it is most of a live chart's build time on
the server (ten times the rest). `tests/test_figures.py` validates every builder's figure instead."""


def new_figure() -> go.Figure:
    """An empty Figure that skips plotly's property validation: 7× faster to fill, which live redraws need.
    The figures built here are fixed code, so validation would only catch our own typos (tests do)."""
    return go.Figure(layout={"template": {}}, _validate=False)  # no template: the app's theme styles it


def seed_band(
    table: dict,
    method: str,
    metric: str,
    points: int = 120,
    stopped: set[tuple[str, int]] | None = None,
    bounds: tuple[float, float] = (-math.inf, math.inf),
):
    """(x, mean, low, high, n) of `metric` over the seeds of `method`, on a common grid of samples.

    The grid runs up to the sample count that every seed still going has reached (the verdict's rule): a
    mean is never one seed's value where the others have not got yet. Each seed is interpolated linearly
    between its records; a run in `stopped` (diverged) counts only up to its last record and then drops out.
    Infinite values (τ_mix not mixed by the cap) count as missing. The band's edges are clipped to `bounds`.
    """
    m = table["method"] == method
    seeds = np.unique(table["seed"][m])
    if len(seeds) == 0:
        return (np.empty(0),) * 4 + (np.empty(0, dtype=int),)
    series, going = [], []
    for s in seeds:
        sel = m & (table["seed"] == s)
        x = table["samples"][sel].astype(float)
        y = table[metric][sel].astype(float)
        y = np.where(np.isfinite(y), y, np.nan)
        series.append((x, y))
        if (method, int(s)) not in (stopped or ()):
            going.append(x[-1])
    x_max = min(going) if going else max(x[-1] for x, _ in series)
    records = [x[x <= x_max] for x, _ in series if len(x) < points]
    grid = np.unique(np.concatenate([np.linspace(0.0, x_max, points), *records]))
    values = np.full((len(series), len(grid)), np.nan)
    for i, (x, y) in enumerate(series):
        inside = grid <= x[-1]
        values[i, inside] = np.interp(grid[inside], x, y) if len(x) > 1 else y[0]
    n = np.sum(~np.isnan(values), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nansum(values, axis=0) / n
        var = np.nansum((values - mean) ** 2, axis=0) / (n - 1)
    sd = np.where(n > 1, np.sqrt(np.where(n > 1, var, 0.0)), 0.0)
    low, high = band_edges(mean, half_widths(sd, n), *bounds)
    return grid, mean, low, high, n


def _add_band(
    fig,
    table,
    method,
    metric,
    name=None,
    dash=None,
    band=True,
    axes=("x", "y"),
    showlegend=True,
    stopped=None,
    bounds=(-math.inf, math.inf),
):
    """The seed mean of `metric` as a line, with its 95% band as a filled area in the method's colour, on the
    given axes (see `seed_band` for `stopped` and `bounds`)."""
    x, mean, lo, hi, n = seed_band(table, method, metric, stopped=stopped, bounds=bounds)
    if len(x) == 0:
        return
    color = COLORS.get(method, "#444")
    label = name or LABELS.get(method, method)
    if band and np.any(n > 1):
        keep = n > 1
        fig.add_trace(
            Scatter(
                x=np.concatenate([x[keep], x[keep][::-1]]),
                y=np.concatenate([hi[keep], lo[keep][::-1]]),
                fill="toself",
                fillcolor=_rgba(color, 0.18),
                mode="lines",  # lines only: below 20 points plotly adds markers, in its default palette
                line={"width": 0, "color": _rgba(color, 0.18)},
                hoverinfo="skip",
                showlegend=False,
                name=f"{label} 95% band",
                xaxis=axes[0],
                yaxis=axes[1],
            )
        )
    fig.add_trace(
        Scatter(
            x=x,
            y=mean,
            name=label,
            mode="lines",
            line={"color": color, "width": 2.5, "dash": dash},
            connectgaps=False,
            xaxis=axes[0],
            yaxis=axes[1],
            showlegend=showlegend,
            legendgroup=label,
        )
    )


def log_ticks(values, max_ticks: int = 7) -> dict:
    """At most `max_ticks` tick values over the positive finite `values`, each labelled in full ("0.002",
    "500", "10⁻⁸"): 1-2-…-9 per decade on a narrow range, 1-2-5, 1 per decade, or every k-th decade on a
    wide one (plotly's own log ticks label minor ticks with a bare digit, and many decades overlap)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if len(v) == 0:
        return {}
    lo, hi = v.min(), v.max()
    k0, k1 = math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1
    ticks = []
    for mantissas in ((1, 2, 3, 4, 5, 6, 7, 8, 9), (1, 2, 5), (1,)):
        ticks = [m * 10.0**k for k in range(k0, k1 + 1) for m in mantissas if lo / 1.2 <= m * 10.0**k <= hi * 1.2]
        if len(ticks) <= max_ticks:
            break
    every = 1
    while len(ticks) > max_ticks:  # many decades: every 2nd, 3rd, … decade
        every += 1
        ticks = [10.0**k for k in range(k0, k1 + 1) if k % every == 0 and lo / 1.2 <= 10.0**k <= hi * 1.2]
    if len(ticks) < 3:  # a narrow range: five geometric steps, two significant digits
        ticks = sorted({float(f"{t:.2g}") for t in np.geomspace(lo, hi, 5)})
    ticks = [float(f"{t:.6g}") for t in ticks]
    return {"tickvals": ticks, "ticktext": [_tick_label(t) for t in ticks]}


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _tick_label(t: float) -> str:
    """ "0.002", "500", "1,000"; powers of ten below 10⁻³ or from 10⁶ on as "10⁻⁸"; others as "2·10⁻⁸"."""
    if 1e-3 <= t < 1e6:
        return f"{t:,.0f}" if t >= 1 else f"{t:.2g}"
    k = math.floor(math.log10(t) + 1e-9)
    m = round(t / 10.0**k, 1)
    power = "10" + str(k).translate(_SUPERSCRIPT)
    return power if m == 1 else f"{m:g}·{power}"


def _rgba(hex_color: str, alpha: float) -> str:
    h = hex_color.lstrip("#")
    r, g, b = (int(h[i : i + 2], 16) for i in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha})"


def _layout(fig, title, ytitle, log_y=False, height=360):
    fig.update_layout(
        title={"text": title, "x": 0.01},
        xaxis={"title": {"text": "samples per run"}},
        yaxis={"title": {"text": ytitle}},
        height=height,
        margin={"l": 60, "r": 20, "t": 50, "b": 40},
        legend={"orientation": "h", "yanchor": "top", "y": -0.22, "xanchor": "left", "x": 0.0},
        font={"size": 14},
    )
    if log_y:
        fig.update_yaxes(type="log")
    return fig


PANEL = (
    ("grad_norm", "Exact policy-gradient norm ‖∇J(θ_t)‖", "‖∇J‖", True),
    ("critic_error", "Critic error ‖V_ω − V_θ‖ (mod constants)", "d-weighted error", False),
    ("tau_mix", "Mixing time τ_mix(θ_t) of the policy's chain", "steps (ε = 1/4)", True),
    ("eta", "Tracker η_t (dashed) against exact J(θ_t)", "average reward", False),
)
"""The four panels of `metrics_panel`: (metric, title, y-axis title, log scale)."""
NONNEGATIVE = {"grad_norm", "critic_error", "tau_mix"}
"""Panel metrics that are never negative (norms, a mixing time): their bands stop at 0. The tracker η_t is not
bounded so (MAC's MLMC estimates of the reward rate go below the least reward), and keeps the plain t band."""
PANEL_TITLE_CHARS = {2: 24, 1: 48}
"""A panel title's longest line, by `metrics_panel`'s columns: a half-width panel of a 1280-pixel page holds
about 24 characters of its bold title without reaching the next panel's, a full-width one 48."""


def panel_title(title: str, columns: int) -> str:
    """`title` in bold, wrapped to lines of at most PANEL_TITLE_CHARS[columns] characters."""
    return "<br>".join(f"<b>{line}</b>" for line in textwrap.wrap(title, PANEL_TITLE_CHARS[columns]))


def panel_bounds(table: dict, metric: str, log: bool) -> tuple[float, float]:
    """The range a panel's band is clipped to. A norm or a mixing time is never negative; on a log axis a
    lower edge at or below 0 would run off the bottom, so the edge is clipped to the smallest positive value
    the seeds recorded (the bottom of the axis's ticks, see `log_ticks`), not drawn in log space: the band
    stays the t interval of the mean drawn, clipped where it leaves what the axis shows."""
    if metric not in NONNEGATIVE:
        return (-math.inf, math.inf)
    if not log:
        return (0.0, math.inf)
    v = np.asarray(table[metric], dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    return (float(v.min()) if len(v) else 0.0, math.inf)


def metrics_panel(table: dict, columns: int = 2, stopped: set[tuple[str, int]] | None = None) -> go.Figure:
    """‖∇J(θ_t)‖, critic error, τ_mix(θ_t) and η_t against J(θ_t), as one 2×2 figure (one chart for the
    browser to redraw instead of four; `columns=1`: the four stacked, for projector mode), mean and 95%
    band over seeds (`stopped`: the runs that stopped early, see `seed_band`). Each panel's title is wrapped to
    its width (`panel_title`), above the panel, with the row above's axis title clear of it."""
    fig = new_figure()
    if columns == 1:
        domains = tuple(((0, 1), (1 - (i + 1) / 4 + 0.075, 1 - i / 4 - 0.06)) for i in range(4))
    else:
        domains = (((0, 0.44), (0.64, 1)), ((0.56, 1), (0.64, 1)), ((0, 0.44), (0, 0.36)), ((0.56, 1), (0, 0.36)))
    layout = {}
    annotations = []
    for i, (metric, title, ytitle, log) in enumerate(PANEL):
        if metric == "tau_mix" and len(table[metric]) and np.all(np.isnan(table[metric])):
            title = f"Mixing time τ_mix(θ_t): not computed above {TAU_MAX_STATES:,} states"
        k = "" if i == 0 else str(i + 1)
        axes = ("x" + k, "y" + k)
        for method in methods_in(table):
            if metric == "eta":
                _add_band(fig, table, method, "J", band=False, axes=axes, showlegend=False, stopped=stopped)
                _add_band(fig, table, method, "eta", dash="dash", axes=axes, showlegend=False, stopped=stopped)
            else:
                bounds = panel_bounds(table, metric, log)
                _add_band(fig, table, method, metric, axes=axes, showlegend=i == 0, stopped=stopped, bounds=bounds)
        (x0, x1), (y0, y1) = domains[i]
        layout["xaxis" + k] = {"domain": [x0, x1], "anchor": axes[1], "title": {"text": "samples per run"}}
        yaxis = {"domain": [y0, y1], "anchor": axes[0], "title": {"text": ytitle}}
        if log:
            yaxis.update(type="log", **log_ticks(table[metric]))
        layout["yaxis" + k] = yaxis
        annotations.append(
            {
                "text": panel_title(title, columns),
                "x": x0,
                "y": y1 + 0.02,
                "xref": "paper",
                "yref": "paper",
                "xanchor": "left",
                "yanchor": "bottom",
                "align": "left",
                "showarrow": False,
                "font": {"size": 15},
                "name": f"title of {metric}",
            }
        )
    fig.update_layout(
        **layout,
        annotations=annotations,
        height=760 if columns == 2 else 1200,
        margin={"l": 70, "r": 20, "t": 70 if columns == 2 else 50, "b": 40},
        legend={"orientation": "h", "yanchor": "top", "y": -0.09 / (3 - columns), "xanchor": "left", "x": 0.0},
        font={"size": 14},
    )
    return fig


def methods_in(table: dict) -> list[str]:
    present = set(table["method"].tolist())
    return [m for m in ("mac", "vanilla") if m in present]


def learning_figure(
    table: dict,
    j_star: float | None = None,
    mean_reward: bool = True,
    title=None,
    j_min: float | None = None,
    stopped: set[tuple[str, int]] | None = None,
) -> go.Figure:
    """Exact J(θ_t) (solid) and the running mean reward (dotted) against samples, with J* as a line. J's band
    stays in [j_min, J*] (j_min: the least average reward of any policy), the values J can take; `stopped`:
    the runs that stopped early (see `seed_band`)."""
    fig = new_figure()
    ceiling = j_star if j_star is not None and math.isfinite(j_star) else math.inf
    floor = min(j_min, ceiling) if j_min is not None and math.isfinite(j_min) else -math.inf
    for method in methods_in(table):
        _add_band(
            fig, table, method, "J", name=f"{LABELS[method]}: exact J(θ)", stopped=stopped, bounds=(floor, ceiling)
        )
        if mean_reward:
            _add_band(
                fig,
                table,
                method,
                "mean_reward",
                name=f"{LABELS[method]}: running mean reward",
                dash="dot",
                band=False,
                stopped=stopped,
            )
    _add_collapses(fig, table)
    if j_star is not None and math.isfinite(j_star):
        fig.add_hline(y=j_star, line={"color": "#333", "dash": "dash"}, annotation_text=f"J* = {j_star:.4g}")
    return _layout(fig, title or "Average reward J(θ_t) — exact, and what the learner saw", "average reward")


def collapse_points(table: dict) -> list[tuple[str, int, int, float]]:
    """(method, seed, samples, J) where each run was flagged collapsed (the first record with `collapsed` = 1)."""
    if "collapsed" not in table or len(table["collapsed"]) == 0:
        return []
    out = []
    flagged = np.asarray(table["collapsed"]) > 0
    for method, seed in sorted(
        {(m, int(s)) for m, s, f in zip(table["method"], table["seed"], flagged, strict=True) if f}
    ):
        m = (table["method"] == method) & (table["seed"] == seed) & flagged
        i = np.flatnonzero(m)[0]
        out.append((method, seed, int(table["samples"][i]), float(table["J"][i])))
    return out


def _add_collapses(fig: go.Figure, table: dict) -> None:
    """An × where a run collapsed (J fell below 1% of J*), one legend entry per method."""
    points = collapse_points(table)
    for method in methods_in(table):
        pts = [p for p in points if p[0] == method]
        if not pts:
            continue
        fig.add_trace(
            Scatter(
                x=[p[2] for p in pts],
                y=[p[3] for p in pts],
                mode="markers",
                marker={"symbol": "x", "size": 11, "color": COLORS.get(method), "line": {"width": 2}},
                name=f"{LABELS[method]}: collapsed",
                text=[f"seed {p[1]} collapsed at {p[2]:,} samples" for p in pts],
                hoverinfo="text",
            )
        )


def rollout_histogram(counts: dict[str, np.ndarray]) -> go.Figure:
    """Share of iterations with each rollout length N, per method."""
    fig = new_figure()
    for method, c in counts.items():
        c = np.asarray(c, dtype=float)
        if c.sum() == 0:
            continue
        n = np.flatnonzero(c)
        fig.add_trace(
            Bar(
                x=[str(v) for v in n],
                y=c[n] / c.sum(),
                name=LABELS.get(method, method),
                marker_color=COLORS.get(method),
            )
        )
    fig.update_layout(barmode="group")
    fig = _layout(fig, "Rollout lengths N per update", "share of updates")
    lengths = sorted({int(v) for c in counts.values() for v in np.flatnonzero(np.asarray(c))})
    fig.update_xaxes(
        title={"text": "rollout length N (samples)"},
        type="category",
        categoryorder="array",
        categoryarray=[str(v) for v in lengths],
    )
    return fig


def reproduce_figure(table: dict, j_star: float, title: str) -> go.Figure:
    """The paper's Figure 1 protocol: exact J against samples, mean and 95% band per method, J* marked."""
    fig = go.Figure(learning_figure(table, j_star, mean_reward=False, title=title).to_dict())  # validated
    fig.update_layout(height=480, template="plotly_white")
    return fig


# -- the MLMC estimator lab ------------------------------------------------------------------------------
LAB_COLORS = {"paper": COLORS["mac"], "reference-code": "#CC79A7", "fixed": COLORS["vanilla"], "level": "#009E73"}
LAB_LABELS = {
    "paper": "MLMC (paper)",
    "reference-code": "MLMC (reference code)",
    "fixed": "fixed-N average (vanilla)",
    "level": "average of T_max samples",
}


def lab_figure(sweep: dict, metric: str, title: str, ytitle: str, log_y: bool = True, noise: bool = False) -> go.Figure:
    """One statistic of each estimator against T_max (log2 axis); `noise` adds the sampling-noise floor."""
    fig = new_figure()
    for name, stats in sweep.items():
        x = [s.t_max for s in stats]
        fig.add_trace(
            Scatter(
                x=x,
                y=[getattr(s, metric) for s in stats],
                name=LAB_LABELS.get(name, name),
                mode="lines+markers",
                line={"color": LAB_COLORS.get(name), "width": 2.5},
            )
        )
        if noise:
            fig.add_trace(
                Scatter(
                    x=x,
                    y=[s.grad_noise for s in stats],
                    name=f"{LAB_LABELS.get(name, name)}: noise floor",
                    mode="lines",
                    line={"color": LAB_COLORS.get(name), "dash": "dot", "width": 1},
                    showlegend=False,
                    hovertemplate="noise floor %{y:.3g}<extra></extra>",
                )
            )
    fig = _layout(fig, title, ytitle, log_y=log_y)
    if log_y:
        values = [getattr(st, m) for stats in sweep.values() for st in stats for m in {metric, "grad_noise"}]
        fig.update_yaxes(**log_ticks(values))
    fig.update_xaxes(title={"text": "T_max (maximum rollout length)"}, type="log", dtick=math.log10(2), tickformat="d")
    fig.update_layout(legend={"y": -0.3})  # below the x axis's title, which a narrow chart's legend overlapped
    return fig


def level_figure(t_max: int, exact_probs: np.ndarray, sampled_levels: np.ndarray, variant: str) -> go.Figure:
    """The law of the level J: exact probabilities against the frequencies in a sample.

    `exact_probs[j-1]` = P(J = j) for j = 1..j_max; for ``paper`` the rest of the mass (J > j_max, rollout
    of one sample, no correction) is drawn as a last bar.
    """
    jm = len(exact_probs)
    labels = [str(j) for j in range(1, jm + 1)]
    probs = list(exact_probs)
    sampled = np.asarray(sampled_levels)
    freq = [float(np.mean(sampled == j)) for j in range(1, jm + 1)]
    if variant == "paper":
        labels.append(f"> {jm}")
        probs.append(1.0 - float(np.sum(exact_probs)))
        freq.append(float(np.mean(sampled > jm)))
    fig = new_figure()
    fig.add_trace(Bar(x=labels, y=probs, name="exact P(level = j)", marker_color="#999"))
    fig.add_trace(Bar(x=labels, y=freq, name="sampled", marker_color=LAB_COLORS.get(variant)))
    fig.update_layout(barmode="group")
    fig = _layout(fig, f"Level j ~ Geom(1/2), {LAB_LABELS.get(variant, variant)}, T_max = {t_max}", "probability")
    fig.update_xaxes(title={"text": "level j (rollout of 2^j samples if 2^j ≤ T_max, else 1 sample)"}, type="category")
    return fig


# -- projector mode ------------------------------------------------------------------------------------
OKABE_ITO = ("#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7", "#000000")
"""The Okabe–Ito palette (colour-blind safe): every chromatic colour in projector mode is one of these."""
PROJECTOR_COLORS = {
    "#3A7BD5": "#0072B2",  # start cell
    "#2E9E4F": "#009E73",  # goal
    "#D1495B": "#D55E00",  # trap
    "#E0A526": "#E69F00",  # sticky
    "#7B2CBF": "#CC79A7",  # a path on the grid
    "#1D3557": "#000000",  # policy arrows
    "#E63946": "#D55E00",  # the shortest path's marks
}
"""Colours of the app's figures with a chosen Okabe–Ito counterpart (others go to the nearest)."""
PROJECTOR_SCALE = 1.6
TITLE_CHARS = 32
"""Projector mode wraps chart titles longer than this (a half-width chart holds about that many)."""
"""Projector mode: type this much larger (at least 1.5×); lines twice as thick."""
_COLOR_RE = re.compile(r"^(?:#([0-9a-fA-F]{6})|rgba?\(\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*([\d.]+)\s*)?\))$")


def _rgb(hex_color: str) -> tuple[int, int, int]:
    h = hex_color.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def projector_color(color):
    """`color` in the Okabe–Ito palette: a known app colour by its counterpart, any other chromatic colour by
    the nearest; greys, white and black (achromatic: channels within 24) stay; an rgba keeps its alpha."""
    if not isinstance(color, str):
        return color
    m = _COLOR_RE.match(color.strip())
    if not m:
        return color  # a named colour or scale: left alone
    if m.group(1):
        rgb, alpha = _rgb("#" + m.group(1)), None
    else:
        rgb, alpha = (int(m.group(2)), int(m.group(3)), int(m.group(4))), m.group(5)
    hexa = "#{:02X}{:02X}{:02X}".format(*rgb)
    if max(rgb) - min(rgb) < 24:
        out = hexa
    elif hexa in PROJECTOR_COLORS:
        out = PROJECTOR_COLORS[hexa]
    else:
        out = min(OKABE_ITO, key=lambda c: sum((a - b) ** 2 for a, b in zip(_rgb(c), rgb, strict=True)))
    if alpha is None:
        return out
    r, g, b = _rgb(out)
    return f"rgba({r},{g},{b},{alpha})"


def _restyle(node, parent: str = ""):
    """Walk a figure's dict: colours to the palette, font sizes × PROJECTOR_SCALE, line widths × 2."""
    if isinstance(node, list):
        return [_restyle(v, parent) for v in node]
    if not isinstance(node, dict):
        return node
    out = {}
    for k, v in node.items():
        if k == "colorscale" and isinstance(v, list):
            out[k] = [[pos, projector_color(c)] for pos, c in v]
        elif "color" in k.lower() and isinstance(v, str):
            out[k] = projector_color(v)
        elif "color" in k.lower() and isinstance(v, list):
            out[k] = [projector_color(c) for c in v]
        elif k == "size" and parent.endswith("font") and isinstance(v, (int, float)):
            out[k] = round(v * PROJECTOR_SCALE, 1)
        elif k == "width" and parent == "line" and isinstance(v, (int, float)) and v > 0:
            out[k] = max(2 * v, 3)
        else:
            out[k] = _restyle(v, k)
    return out


def projector_figure(fig: go.Figure) -> go.Figure:
    """The same figure for a projector: type ≥ 1.5× larger, lines twice as thick, black on white with dark
    axes and grid, and every colour from the Okabe–Ito palette."""
    d = _restyle(fig.to_dict())
    layout = d.setdefault("layout", {})
    font = layout.setdefault("font", {})
    font["size"] = max(font.get("size", 12 * PROJECTOR_SCALE), round(12 * PROJECTOR_SCALE, 1))
    font["color"] = "#000000"
    layout.update(paper_bgcolor="#FFFFFF", plot_bgcolor="#FFFFFF")
    margin = layout.setdefault("margin", {})
    for side, default in (("l", 80), ("b", 80), ("t", 100), ("r", 20)):
        margin[side] = round(margin.get(side, default) * 1.3)
    if "height" in layout:
        layout["height"] = round(layout["height"] * 1.25)
    axes = [k for k in layout if re.fullmatch(r"[xy]axis\d*", k)] or ["xaxis", "yaxis"]
    for k in axes:
        ax = layout.setdefault(k, {})
        ax.update(
            linecolor="#000000",
            gridcolor="#A0A0A0",
            zerolinecolor="#606060",
            showline=True,
            linewidth=2,
            tickcolor="#000000",
            automargin=True,
        )
        ax.setdefault("tickfont", {})["color"] = "#000000"  # the app's theme would grey these
        title = ax.setdefault("title", {})
        if isinstance(title, dict):
            title.setdefault("font", {})["color"] = "#000000"
    if isinstance(layout.get("title"), dict):
        layout["title"].setdefault("font", {})["color"] = "#000000"
        text = layout["title"].get("text") or ""
        if len(text) > TITLE_CHARS and "<br>" not in text:  # larger type: a long title wraps, not clips
            lines = textwrap.wrap(text, TITLE_CHARS)
            layout["title"]["text"] = "<br>".join(lines)
            margin["t"] += 30 * (len(lines) - 1)
    legend_font = layout.setdefault("legend", {}).setdefault("font", {})
    legend_font["color"] = "#000000"
    legend = layout.get("legend", {})
    if legend.get("y", 1) < 0:  # a legend below the plot: clear the larger x-axis title
        legend["y"] = legend["y"] * 1.8
    for trace in d.get("data", []):
        if trace.get("type") in ("scatter", None) and "lines" in str(trace.get("mode", "lines")):
            line = trace.setdefault("line", {})
            line.setdefault("width", 4)
    return go.Figure(d, skip_invalid=False, _validate=False)
