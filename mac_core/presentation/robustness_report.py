"""Part C's robustness result in figures and words: the Findings page, REPRODUCTION.md and the figure file.

Everything here reads the robustness table (`mac_core.experiments.robustness`, robustness.csv): one row per
method × formulation × fixed (setting, step size), its slowdowns over the grids and the setting a user who does
not know τ_mix would be given (chosen on the tuning seeds).
"""

from __future__ import annotations

from mac_core.experiments import robustness
from mac_core.learning.config import METHOD_LABELS as LABELS

from .figures import COLORS

FORMULATIONS = ("continue", "episodes", "restart")
PROMISE = (
    "MAC's promise is that one T_max serves chains that mix fast or slowly, where vanilla's N must be tuned to each "
    "chain. Each method gets **one** setting and step size for every grid of part C, and pays its slowdown against "
    "the best on each grid."
)
"""What the robustness comparison asks (REPRODUCTION.md and the Findings page)."""
OUTCOME_WORDS = {
    "mac": "MAC is the safer choice",
    "vanilla": "vanilla AC is the safer choice",
    "none": "neither is clearly the safer choice",
}


def _f(row: dict, key: str) -> float:
    return float(row[key])


def times(x: float) -> str:
    """A slowdown as the page prints it: 2.5×, 14×, 120×."""
    return f"{x:.2g}×" if x < 10 else f"{x:.0f}×"


def _setting(row: dict) -> str:
    return f"{row['setting']} @ {_f(row, 'lr'):g}"


def robustness_figure(robust: list[dict]):
    """Per formulation, every fixed setting's geometric-mean slowdown against the best of either method on
    each grid (log y, 95% interval over seeds), MAC's and vanilla's side by side; the worst grid as a hollow
    mark; the settings chosen on the tuning seeds ringed."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=1, cols=len(FORMULATIONS), subplot_titles=FORMULATIONS, shared_yaxes=True)
    fig.update_layout(template={})
    for col, form in enumerate(FORMULATIONS, start=1):
        for m in ("mac", "vanilla"):
            rows = sorted(
                (r for r in robust if r["formulation"] == form and r["method"] == m),
                key=lambda r: (int(r["setting"].split()[-1]), _f(r, "lr")),
            )
            if not rows:
                continue
            x = [_setting(r) for r in rows]
            y = [_f(r, "geomean_vs_any") for r in rows]
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="markers",
                    name=f"{LABELS[m]}: geometric mean",
                    legendgroup=m,
                    showlegend=col == 1,
                    marker={
                        "color": COLORS[m],
                        "size": [16 if r["chosen"] == "yes" else 9 for r in rows],
                        "line": {"width": [3 if r["chosen"] == "yes" else 0 for r in rows], "color": "#222"},
                    },
                    error_y={
                        "type": "data",
                        "symmetric": False,
                        "array": [_f(r, "geomean_vs_any_high") - v for r, v in zip(rows, y, strict=True)],
                        "arrayminus": [v - _f(r, "geomean_vs_any_low") for r, v in zip(rows, y, strict=True)],
                        "color": COLORS[m],
                    },
                    text=[
                        f"{LABELS[m]} {_setting(r)}, {form}<br>geometric mean {_f(r, 'geomean_vs_any'):.3g} "
                        f"(95% {_f(r, 'geomean_vs_any_low'):.3g}–{_f(r, 'geomean_vs_any_high'):.3g})<br>worst "
                        f"{_f(r, 'worst_vs_any'):.3g}; reaches 0.9 J* on {r['reached']} of {r['grids']} grids"
                        + ("<br>chosen on the tuning seeds" if r["chosen"] == "yes" else "")
                        for r in rows
                    ],
                    hoverinfo="text",
                ),
                row=1,
                col=col,
            )
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=[_f(r, "worst_vs_any") for r in rows],
                    mode="markers",
                    name=f"{LABELS[m]}: worst grid",
                    legendgroup=m,
                    showlegend=col == 1,
                    marker={"color": COLORS[m], "size": 9, "symbol": "circle-open"},
                    hoverinfo="skip",
                ),
                row=1,
                col=col,
            )
        fig.add_hline(y=1, line={"color": "#555", "dash": "dash"}, row=1, col=col)
        fig.update_xaxes(title={"text": "fixed setting @ step size"}, tickangle=-60, row=1, col=col)
    fig.update_yaxes(type="log", row=1, col=1, title={"text": "slowdown vs the best of either method (log)"})
    fig.update_yaxes(type="log")
    fig.update_layout(
        title={"text": "One setting for every grid: samples to 0.9 J* over the best on each grid"},
        height=560,
        legend={"orientation": "h", "y": -0.45},
        margin={"b": 170},
    )
    return fig


def verdict_sentence(robust: list[dict], formulation: str) -> str | None:
    """One sentence: which method's chosen fixed setting is the safer choice in `formulation`, and why."""
    v = robustness.safer(robust, formulation)
    if v is None:
        return None
    mac, van = v["mac"], v["vanilla"]

    def part(r: dict) -> str:
        return (
            f"{LABELS[r['method']]} at {_setting(r)}: {times(_f(r, 'geomean_vs_any'))} the best on average "
            f"(95% {times(_f(r, 'geomean_vs_any_low'))}–{times(_f(r, 'geomean_vs_any_high'))}), "
            f"{times(_f(r, 'worst_vs_any'))} on its worst grid ({r['worst_grid']})"
        )

    return f"*{formulation}*: {OUTCOME_WORDS[v['outcome']]} — {part(mac)}; {part(van)}."


def markdown_section(robust: list[dict], figure: str | None = None) -> str:
    """REPRODUCTION.md's robustness section: what was asked, the verdict per formulation, the chosen settings'
    table, and (with `figure`, a path) the figure."""
    if not robust:
        return ""
    lines = [
        "## Robustness: one setting for every grid",
        "",
        PROMISE,
        "",
        "A setting's slowdown on a grid is its samples to 0.9 J* (the geometric mean over the report seeds; a seed "
        "that never gets there counts at the budget, a lower bound) over the best such figure on that grid (either "
        "method, any setting and step size); where no setting gets there, final J/J* decides. The setting each "
        "method gets is chosen on the tuning seeds alone (the least worst-case slowdown there) and judged on the "
        "report seeds; intervals are 95% t-intervals over seeds of the geometric mean over the grids. The whole "
        "table is `mac_core/data/robustness.csv`.",
        "",
    ]
    lines += [f"- {s}" for s in (verdict_sentence(robust, f) for f in FORMULATIONS) if s]
    if figure:
        lines += ["", f"![Robustness]({figure})"]
    lines += [
        "",
        "| formulation | method | chosen setting | geometric mean (95%) | worst (grid) | reaches 0.9 J* |",
        "|---|---|---|---|---|---|",
    ]
    for r in robust:
        if r["chosen"] == "yes":
            lines.append(
                f"| {r['formulation']} | {LABELS[r['method']]} | {_setting(r)} | {_f(r, 'geomean_vs_any'):.3g} "
                f"({_f(r, 'geomean_vs_any_low'):.3g}–{_f(r, 'geomean_vs_any_high'):.3g}) | "
                f"{_f(r, 'worst_vs_any'):.3g} ({r['worst_grid']}) | {r['reached']} of {r['grids']} grids |"
            )
    return "\n".join(lines) + "\n"
