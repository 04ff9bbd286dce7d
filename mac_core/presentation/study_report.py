"""The study's report: its figures, the Findings page's sentences and the markdown tables."""

from __future__ import annotations

import math
import os
import time

from mac_core.experiments.study import (
    FINDINGS_CSV,
    FORMULATION_NAMES,
    PAPER_GRIDS,
    PROTOCOL_NAMES,
    _num,
    read_findings,
    read_rows,
    run_study,
    summarise,
    write_findings,
)
from mac_core.learning.config import METHOD_LABELS as LABELS

from .figures import COLORS, new_figure

FORMULATION_COLORS = {"continue": "#0072B2", "episodes": "#009E73", "restart": "#D55E00"}


# -- figures ------------------------------------------------------------------------------------------------
def protocols_figure(findings: list[dict], grid: str, budget_factor: int = 1):
    """Part A: final J/J* (mean, 95% interval over seeds) of both methods per protocol × formulation on one grid."""
    import plotly.graph_objects as go

    rows = [f for f in findings if f["part"] == "A" and f["map"] == grid]
    budgets = sorted({int(f["budget"]) for f in rows})
    if not budgets:
        return new_figure()
    budget = budgets[0] if budget_factor == 1 else budgets[-1]
    rows = [f for f in rows if int(f["budget"]) == budget]
    fig = new_figure()
    for m in ("mac", "vanilla"):
        x = [[f["protocol"] for f in rows], [f["formulation"] for f in rows]]
        fig.add_trace(
            go.Bar(
                x=x,
                y=[float(f[f"{m}_final"]) for f in rows],
                error_y={"type": "data", "array": [float(f[f"{m}_final_ci"]) for f in rows]},
                name=LABELS[m],
                marker_color=COLORS[m],
            )
        )
    fig.update_layout(
        barmode="group",
        title={"text": f"{grid}: final J/J* after {budget:,} samples per run (95% intervals over seeds)"},
        yaxis={"title": {"text": "exact J(θ) / J*"}, "range": [0, 1.05]},
        xaxis={"title": {"text": "protocol / formulation"}},
        legend={"orientation": "h", "y": -0.25},
        margin={"t": 60, "b": 110},
    )
    return fig


def regime_figure(findings: list[dict]):
    """Part B: vanilla/MAC samples to 0.9 J* (0.5 where neither reached 0.9) against τ_mix(uniform), one
    marker per grid, one colour per formulation; triangles are bounds (one method never got there)."""
    import plotly.graph_objects as go

    fig = new_figure()
    kinds = {
        "=": ("circle", ""),
        ">": ("triangle-up", ": ▲ bound, vanilla never got there"),
        "<": ("triangle-down", ": ▼ bound, MAC never got there"),
    }
    for form in FORMULATION_NAMES:
        rows = [f for f in findings if f["part"] == "B" and f["formulation"] == form and f["ratio"] not in ("", "nan")]
        for bound, (symbol, suffix) in kinds.items():
            pts = [f for f in rows if f["ratio_bound"] == bound]
            if not pts:
                continue
            fig.add_trace(
                go.Scatter(
                    x=[float(f["tau_mix_uniform"]) for f in pts],
                    y=[float(f["ratio"]) for f in pts],
                    mode="markers",
                    name=form + suffix,
                    marker={
                        "color": FORMULATION_COLORS[form],
                        "size": 13,
                        "symbol": symbol,
                        "line": {"width": 1, "color": "#222"},
                    },  # fmt: skip
                    text=[
                        f"{f['map']}: {f['formulation']}<br>MAC {f['mac_setting']} (step {f['mac_lr']}) vs vanilla "
                        f"{f['vanilla_setting']} (step {f['vanilla_lr']})<br>ratio {f['ratio_bound']} "
                        f"{float(f['ratio']):.3g} (to {f['ratio_level']}% of J*)"
                        for f in pts
                    ],
                    hoverinfo="text",
                )
            )
    fig.add_hline(y=1, line={"color": "#555", "dash": "dash"}, annotation_text="level")
    fig.update_layout(
        title={"text": "Where MLMC pays: vanilla's samples to 0.9 J* over MAC's (above 1: MAC faster)"},
        xaxis={
            "title": {"text": "mixing time τ_mix of the uniform policy (steps, log)"},
            "type": "log",
            "tickvals": [20, 50, 100, 200, 500, 1000, 2000, 5000],
        },  # fmt: skip
        yaxis={
            "title": {"text": "vanilla / MAC samples to 0.9 J* (0.5 J*), log"},
            "type": "log",
            "tickvals": [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100],
        },  # fmt: skip
        legend={"title": {"text": "formulation"}},
    )
    return fig


def figures(findings: list[dict]) -> dict:
    """{file stem: figure} of the study."""
    out = {"regime-map": regime_figure(findings)}
    for grid in PAPER_GRIDS:
        out[f"{grid}-paper-budget"] = protocols_figure(findings, grid, 1)
        out[f"{grid}-5x-budget"] = protocols_figure(findings, grid, 5)
    return out


def main(out: str, quick: bool = False, png_dir: str | None = None, findings_path: str = FINDINGS_CSV, **kw) -> dict:
    """Run the study, write the findings table and (with `png_dir`) the figures as PNG; returns timings."""
    t0 = time.perf_counter()
    run_study(out, quick=quick, **kw)
    wall = time.perf_counter() - t0
    findings = summarise(read_rows(os.path.join(out, "sweep.csv")), read_rows(os.path.join(out, "regime", "sweep.csv")))
    write_findings(findings, findings_path)
    with open(os.path.join(out, "tables.md"), "w", encoding="utf-8") as fh:
        fh.write(markdown_tables(read_findings(findings_path)))
    if png_dir:
        os.makedirs(png_dir, exist_ok=True)
        for name, fig in figures(read_findings(findings_path)).items():
            fig.write_image(os.path.join(png_dir, f"{name}.png"), width=1000, height=560, scale=1)
    return {"wall_time": wall, "findings": len(findings)}


# -- headlines (the Findings page's sentences, made from the table so they are true of it) ---------------
FORMULATION_WORDS = {
    "continue": "rollouts that continue the chain (the paper)",
    "episodes": "episodes of 200 samples (the authors' code)",
    "restart": "every rollout restarting at S",
}


def _samples(x: str) -> str:
    v = _num(x)
    return "never (within the budget)" if not math.isfinite(v) else f"{v:,.0f}"


def sentence(row: dict) -> str:
    """One plain sentence for a finding, with its numbers."""
    where = f"{row['map']}, {FORMULATION_WORDS.get(row['formulation'], row['formulation'])}"
    nums = (
        f"MAC ({row['mac_setting']}, step {float(row['mac_lr']):g}) {float(row['mac_final']):.2f} ± "
        f"{float(row['mac_final_ci']):.2f} J* vs vanilla ({row['vanilla_setting']}, step {float(row['vanilla_lr']):g}) "
        f"{float(row['vanilla_final']):.2f} ± {float(row['vanilla_final_ci']):.2f} J* after {int(row['budget']):,} samples"
    )
    verdict = row["verdict"]
    if row["part"] == "A":
        return f"{where}, protocol {row['protocol']}: **{verdict}** — {nums}."
    speed = ""
    if row.get("ratio_bound") in ("=", ">", "<") and row.get("ratio") not in ("", "nan"):
        level = row["ratio_level"]
        speed = (
            f"; samples to {level}% of J*: MAC {_samples(row[f'mac_to_{level}'])}, vanilla "
            f"{_samples(row[f'vanilla_to_{level}'])}"
        )
    return f"{where}, each at its best: **{verdict}** — {nums}{speed}."


def headlines(findings: list[dict]) -> list[dict]:
    """The findings worth one click: on each paper grid the paper protocol in each formulation (paper budget),
    and in each formulation of the regime map the grid where MAC gains most and the one where it loses most."""
    out = []
    a = [f for f in findings if f["part"] == "A" and f["protocol"] == "paper"]
    for grid in PAPER_GRIDS:
        rows = [f for f in a if f["map"] == grid]
        if rows:
            budget = min(int(f["budget"]) for f in rows)
            out += [f for f in rows if int(f["budget"]) == budget]
    b = [f for f in findings if f["part"] == "B" and f.get("ratio") not in ("", "nan", None)]
    for form in FORMULATION_NAMES:
        rows = sorted((f for f in b if f["formulation"] == form), key=lambda f: float(f["ratio"]))
        if rows:
            out.append(rows[-1])
            if rows[0] is not rows[-1]:
                out.append(rows[0])
    return out


# -- tables for REPRODUCTION.md ---------------------------------------------------------------------------
def _pm(row: dict, m: str) -> str:
    return f"{float(row[f'{m}_final']):.3f} ± {float(row[f'{m}_final_ci']):.3f}"


def markdown_tables(findings: list[dict]) -> str:
    """The findings as Markdown tables (part A per paper grid, part B the regime map)."""
    out = []
    for grid in PAPER_GRIDS:
        rows = [f for f in findings if f["part"] == "A" and f["map"] == grid]
        if not rows:
            continue
        budgets = sorted({int(f["budget"]) for f in rows})
        out.append(f"**{grid}** (final J/J*, mean ± 95% interval over {rows[0]['seeds']} seeds; MAC "
                   f"{rows[0]['mac_setting']}, vanilla {rows[0]['vanilla_setting']})\n")  # fmt: skip
        head = "| protocol | formulation | " + " | ".join(
            f"MAC @ {b:,} | vanilla @ {b:,} | verdict @ {b:,}" for b in budgets
        )
        out += [head + " |", "|" + "---|" * (2 + 3 * len(budgets))]
        for protocol in PROTOCOL_NAMES:
            for form in FORMULATION_NAMES:
                cells = []
                for b in budgets:
                    f = next(
                        (f for f in rows if (f["protocol"], f["formulation"], int(f["budget"])) == (protocol, form, b)),
                        None,
                    )
                    if f is None:
                        cells += ["", "", ""]
                        continue
                    lr = "" if protocol != "fair" else f" (step {float(f['mac_lr']):g})"
                    lrv = "" if protocol != "fair" else f" (step {float(f['vanilla_lr']):g})"
                    cells += [_pm(f, "mac") + lr, _pm(f, "vanilla") + lrv, f["verdict"]]
                out.append(f"| {protocol} | {form} | " + " | ".join(cells) + " |")
        out.append("")
    rows = [f for f in findings if f["part"] == "B"]
    if rows:
        out.append(f"**Regime map** ({int(rows[0]['budget']):,} samples per run; best setting and step size per method "
                   f"by the tuning run's area under J/J*; medians over {rows[0]['seeds']} fresh seeds)\n")  # fmt: skip
        out.append("| grid | τ_mix(uniform) | formulation | best MAC | best vanilla | MAC final | vanilla final | "
                   "MAC to 0.9 / 0.5 J* | vanilla to 0.9 / 0.5 J* | vanilla/MAC | verdict |")  # fmt: skip
        out.append("|" + "---|" * 11)
        for f in rows:
            ratio = (
                ""
                if f["ratio"] in ("", "nan")
                else f"{f['ratio_bound'].replace('=', '')}{float(f['ratio']):.3g} (to {f['ratio_level']}%)"
            )
            out.append(
                f"| {f['map']} | {float(f['tau_mix_uniform']):.0f} | {f['formulation']} | {f['mac_setting']} @ "
                f"{float(f['mac_lr']):g} | {f['vanilla_setting']} @ {float(f['vanilla_lr']):g} | {_pm(f, 'mac')} | "
                f"{_pm(f, 'vanilla')} | {_samples(f['mac_to_90'])} / {_samples(f['mac_to_50'])} | "
                f"{_samples(f['vanilla_to_90'])} / {_samples(f['vanilla_to_50'])} | {ratio} | {f['verdict']} |"
            )
    return "\n".join(out) + "\n"
