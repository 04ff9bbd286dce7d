"""The study's report: its figures, the Findings page's sentences and the markdown tables."""

from __future__ import annotations

import functools
import math
import os
import time

from mac_core.experiments import robustness
from mac_core.experiments.study import (
    FINDINGS_CSV,
    FORMULATION_NAMES,
    FORMULATIONS,
    LONG_BUDGET,
    NETWORK_FEATURES,
    PAPER_GRIDS,
    PROTOCOL_NAMES,
    VERDICTS,
    _num,
    networks_path,
    read_findings,
    robustness_path,
    run_study,
    summarise,
    write_findings,
)
from mac_core.experiments.sweep import RECORD_POINTS
from mac_core.learning.config import METHOD_LABELS as LABELS
from mac_core.learning.estimators import expected_rollout_length

from . import networks_report, robustness_report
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


def regime_figure(findings: list[dict], part: str = "B"):
    """Part B (or B′): vanilla/MAC samples to 0.9 J* (0.5 where neither reached 0.9) against τ_mix(uniform),
    one marker per grid, one colour per formulation; triangles are bounds (one method never got there)."""
    import plotly.graph_objects as go

    fig = new_figure()
    kinds = {
        "=": ("circle", ""),
        ">": ("triangle-up", ": ▲ bound, vanilla never got there"),
        "<": ("triangle-down", ": ▼ bound, MAC never got there"),
    }
    for form in FORMULATION_NAMES:
        rows = [f for f in findings if f["part"] == part and f["formulation"] == form and f["ratio"] not in ("", "nan")]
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
                    },
                    text=[
                        f"{f['map']}: {f['formulation']}<br>MAC {f['mac_setting']} (step {f['mac_lr']}) vs vanilla "
                        f"{f['vanilla_setting']} (step {f['vanilla_lr']})<br>ratio {f['ratio_bound']} "
                        f"{float(f['ratio']):.3g} (to {f['ratio_level']}% of J*)"
                        for f in pts
                    ],
                    hoverinfo="text",
                )
            )
    fig.add_hline(y=1, line={"color": "#555", "dash": "dash"}, annotation_text="equally fast")
    budgets = sorted({int(f["budget"]) for f in findings if f["part"] == part})
    per_run = f", {budgets[0]:,} samples per run" if len(budgets) == 1 else ""
    fig.update_layout(
        title={"text": f"Where MLMC pays: vanilla's samples to 0.9 J* over MAC's (above 1: MAC faster){per_run}"},
        xaxis={
            "title": {"text": "mixing time τ_mix of the uniform policy (steps, log)"},
            "type": "log",
            "tickvals": [20, 50, 100, 200, 500, 1000, 2000, 5000],
        },
        yaxis={
            "title": {"text": "vanilla / MAC samples to 0.9 J* (0.5 J*), log"},
            "type": "log",
            "tickvals": [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100],
        },
        legend={"title": {"text": "formulation"}},
    )
    return fig


def figures(findings: list[dict], robust: list[dict] = ()) -> dict:
    """{file stem: figure} of the study (with `robust`, part C's robustness table, its figure too)."""
    out = {"regime-map": regime_figure(findings), "regime-map-restart-3M": regime_figure(findings, "B′")}
    if any(f["part"] == "C" for f in findings):
        out["regime-map-reach"] = regime_figure(findings, "C")
    if robust:
        out["robustness"] = robustness_report.robustness_figure(robust)
    for grid in PAPER_GRIDS:
        out[f"{grid}-paper-budget"] = protocols_figure(findings, grid, 1)
        out[f"{grid}-5x-budget"] = protocols_figure(findings, grid, 5)
    return out


# -- headlines (the Findings page's sentences, made from the table so they are true of it) ---------------
FORMULATION_WORDS = {
    "continue": "rollouts that continue the chain (the paper)",
    "episodes": "episodes of 200 samples (the authors' code)",
    "restart": "every rollout restarting at S",
}


def _samples(x: str) -> str:
    v = _num(x)
    return "never (within the budget)" if not math.isfinite(v) else f"{v:,.0f}"


NAMES = {"mac": "MAC", "vanilla": "vanilla"}


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _t_max(row: dict) -> int:
    return int(row["mac_setting"].removeprefix("T_max "))


def _n(row: dict) -> int:
    return int(row["vanilla_setting"].removeprefix("N "))


def _variant(row: dict) -> str:
    from mac_core.experiments.study import finding_config

    return finding_config(row).mlmc_variant


def goal_distance(row: dict) -> int | None:
    """Steps from S to the nearest goal on a finding's grid (None: no goal is reachable)."""
    from mac_core.experiments.study import finding_config

    return finding_config(row).grid_spec().shortest_path()


def goal_out_of_reach(row: dict) -> bool:
    """Every rollout restarts at S and neither MAC's longest rollout (T_max) nor vanilla's N reaches the goal:
    no rollout ever sees the reward."""
    d = goal_distance(row)
    return row["formulation"] == "restart" and d is not None and max(_t_max(row), _n(row)) < d


def _at_uniform(row: dict) -> bool:
    """Both methods ended at the uniform policy's J/J* (to the table's rounding)."""
    from mac_core.experiments.study import finding_config

    u = _uniform_ratio_of(finding_config(row).grid_spec().to_json())
    return all(abs(float(row[f"{m}_final"]) - u) < 0.0005 for m in ("mac", "vanilla"))


def _reach(row: dict, m: str, level: str) -> float:
    return _num(row.get(f"{m}_to_{level}", ""))


def _why_ahead(row: dict, w: str) -> str:
    """What the winner `w` does better, from the samples to 0.9 and 0.5 J*."""
    lose = "vanilla" if w == "mac" else "mac"
    W = NAMES[w]
    for level, words in (("90", "0.9 J*"), ("50", "half of J*")):
        a, b = _reach(row, w, level), _reach(row, lose, level)
        if math.isfinite(a) and not math.isfinite(b):
            return f"only {W} reaches {words} within the budget"
        if math.isfinite(a) and math.isfinite(b) and a < b:
            return f"{W} reaches {words} {b / a:.1f}× sooner"
    if max(float(row["mac_final"]), float(row["vanilla_final"])) < 0.5:
        return f"{W} ends higher, though neither gets halfway to J*"
    return f"{W} ends higher"


def restart_lesson(row: dict):
    """For a finding whose rollouts restart at S: (lesson index, step index, the lesson's calibration name) of
    lesson 3's restart step on the same grid (the 6×6 step on other grids), where T_max reaches the goal;
    None for the other formulations."""
    if row["formulation"] != "restart":
        return None
    from .lessons import CLAIM_CONFIGS, LESSONS

    name = "restart-10" if row["map"] == "paper-10x10" else "restart-6"
    cfg = dict(CLAIM_CONFIGS)[name]
    i = len(LESSONS) - 1
    k = next(k for k, step in enumerate(LESSONS[i].steps) if step.train == cfg)
    return i, k, name


def restart_note(row: dict) -> str:
    """The sentence of a restart finding about T_max: it must reach the goal, and lesson 3's experiment whose
    T_max does (its calibration's means)."""
    where = restart_lesson(row)
    if where is None:
        return ""
    from .lessons import LESSONS, calibration

    i, k, name = where
    cal = calibration(name)
    d = goal_distance(row)
    mac, van = (float(cal.final[m].mean()) for m in ("mac", "vanilla"))
    return (
        f"From S, T_max must reach the goal ({d} steps away): in lesson {i + 1}, step {k + 1} "
        f"(“{LESSONS[i].steps[k].title}”, T_max {cal.config.t_max}) MAC reaches {mac:.2f} J* while vanilla "
        f"stays at {van:.3f}."
    )


def takeaway(row: dict) -> str:
    """The finding in plain words, before its numbers: the verdict and what it comes from."""
    verdict = row["verdict"]
    d = goal_distance(row)
    if goal_out_of_reach(row):
        paper = "the paper's " if PAPER_GRIDS.get(row["map"], (None,))[0] == _t_max(row) else ""
        what = (
            f"every rollout starts at S, and {paper}T_max {_t_max(row)} is shorter than the {d} steps from S to the "
            "goal, so no rollout ever sees the reward"
        )
        if _at_uniform(row):
            what += "; both stay at the uniform policy's J"
        return f"**{_cap(verdict)}: {what}.**"
    if verdict == "MAC ahead":
        why = _why_ahead(row, "mac")
        if row["formulation"] == "restart" and d is not None and _t_max(row) >= d:
            if _n(row) < d:
                why = (
                    f"every rollout starts at S, and MAC's T_max {_t_max(row)} reaches the goal {d} steps away while "
                    f"vanilla's N {_n(row)} does not; {why}"
                )
            else:
                cost = expected_rollout_length(_variant(row), _t_max(row))
                why = (
                    f"from S both reach the goal {d} steps away, but a vanilla update costs {_n(row)} samples and a "
                    f"MAC update {cost:.1f} on average; {why}"
                )
        return f"**MAC ahead: {why}.**"
    if verdict == "vanilla ahead":
        return f"**Vanilla ahead: {_why_ahead(row, 'vanilla')}.**"
    finals = [float(row[f"{m}_final"]) for m in ("mac", "vanilla")]
    if min(finals) >= 0.9:
        return f"**{_cap(verdict)}: both methods end within {1 - min(finals):.0%} of J*.**"
    if max(finals) < 0.5:
        return f"**{_cap(verdict)}: neither method gets halfway to J* within the budget.**"
    wide = max(("mac", "vanilla"), key=lambda m: float(row[f"{m}_final_ci"]))
    if float(row[f"{wide}_final_ci"]) > 0.1:
        return f"**{_cap(verdict)}: {NAMES[wide]}'s seeds spread too widely to tell the methods apart.**"
    return f"**{_cap(verdict)}: the two methods' 95% intervals overlap.**"


def sentence(row: dict) -> str:
    """A finding in a few plain sentences: its takeaway, then where and its numbers (and for a restart finding
    what T_max must reach)."""
    where = f"{row['map']}, {FORMULATION_WORDS.get(row['formulation'], row['formulation'])}"
    where += f", protocol {row['protocol']}" if row["part"] == "A" else ", each at its best"
    nums = (
        f"MAC ({row['mac_setting']}, step {float(row['mac_lr']):g}) {float(row['mac_final']):.3f} ± "
        f"{float(row['mac_final_ci']):.3f} J* vs vanilla ({row['vanilla_setting']}, step {float(row['vanilla_lr']):g}) "
        f"{float(row['vanilla_final']):.3f} ± {float(row['vanilla_final_ci']):.3f} J* after {int(row['budget']):,} "
        f"samples, {row['seeds']} seeds"
    )
    speed = ""
    if row["part"] != "A" and row.get("ratio_bound") in ("=", ">", "<") and row.get("ratio") not in ("", "nan"):
        level = row["ratio_level"]
        speed = (
            f"; samples to {level}% of J*: MAC {_samples(row[f'mac_to_{level}'])}, vanilla "
            f"{_samples(row[f'vanilla_to_{level}'])}"
        )
    note = restart_note(row)
    text = f"{takeaway(row)} {where}: {nums}{speed}." + (f" {note}" if note else "")
    return text.replace("J*", "J\\*")  # Markdown: the star of J* is not emphasis (it would end the bold)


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


# -- REPRODUCTION.md: tables and prose, every number read from the findings table or the study's plan -------
FIGURE_SIZE = {"width": 1000, "height": 560, "scale": 1}
REPORT_MD = "REPRODUCTION.md"
FIGURE_DIR = os.path.join("docs", "study")
"""Where `study --report-only` writes by default (relative to the working directory: the repository's root)."""


def _pm(row: dict, m: str) -> str:
    return f"{float(row[f'{m}_final']):.3f} ± {float(row[f'{m}_final_ci']):.3f}"


def _short(x: float) -> str:
    """A sample count in words: 3M, 1.59M, 301k."""
    if x >= 1e9:
        return f"{x / 1e9:.3g}G"
    if x >= 1e6:
        return f"{x / 1e6:.3g}M"
    return f"{x / 1e3:.3g}k" if x >= 1e3 else f"{x:.0f}"


def _grid(name: str) -> str:
    return name.removeprefix("paper-").replace("x", "×") if name in PAPER_GRIDS else name


def _join(items: list[str]) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _rows(findings: list[dict], part: str, **match) -> list[dict]:
    return [f for f in findings if f["part"] == part and all(f[k] == v for k, v in match.items())]


def _budgets(findings: list[dict], grid: str) -> list[int]:
    return sorted({int(f["budget"]) for f in _rows(findings, "A", map=grid)})


def _a(findings: list[dict], grid: str, protocol: str, formulation: str, factor: int) -> dict | None:
    """The part A finding at the paper's budget (`factor` 1) or the larger one (`factor` 5)."""
    budgets = _budgets(findings, grid)
    budget = budgets[0] if factor == 1 else budgets[-1]
    rows = _rows(findings, "A", map=grid, protocol=protocol, formulation=formulation)
    return next((f for f in rows if int(f["budget"]) == budget), None)


def _cell(row: dict, with_grid: bool = True) -> str:
    where = f"{_grid(row['map'])} at {_short(int(row['budget']))}: " if with_grid else ""
    return f"{where}MAC {_pm(row, 'mac')} vs vanilla {_pm(row, 'vanilla')} J*, {row['verdict']}"


def _cells(findings: list[dict], protocol: str, formulation: str, factors=(1, 5)) -> list[dict]:
    out = [_a(findings, g, protocol, formulation, k) for k in factors for g in PAPER_GRIDS]
    return [f for f in out if f is not None]


def _tally(rows: list[dict]) -> str:
    counts = {v: sum(1 for f in rows if f["verdict"] == v) for v in VERDICTS}
    if len(rows) and max(counts.values()) == len(rows):
        return f"{next(v for v, n in counts.items() if n)} in all {len(rows)}"
    return ", ".join(f"{v} in {n}" for v, n in counts.items() if n) + f" (of {len(rows)})"


def _heading(rows: list[dict]) -> str:
    """What the verdicts of some part A findings say about MAC, in a few words."""
    ahead = [f for f in rows if f["verdict"] == "MAC ahead"]
    if not ahead:
        return "no edge for MAC"
    later = [
        next(
            (
                g
                for g in rows
                if (g["map"], g["protocol"], g["formulation"]) == (f["map"], f["protocol"], f["formulation"])
                and int(g["budget"]) > int(f["budget"])
            ),
            None,
        )
        for f in ahead
    ]
    if all(g is not None and g["verdict"] != "MAC ahead" for g in later):
        return f"an edge at the paper's budget that is gone at {LONG_BUDGET}× it"
    return f"MAC ahead in {len(ahead)} of {len(rows)}"


def _regime_summary(rows: list[dict]) -> str:
    """What a formulation's regime-map findings say, grid by grid: who reaches 0.9 J* (or 0.5) first."""
    parts = []
    faster = {"vanilla": [], "MAC": [], "tie": []}
    for f in rows:
        if f["ratio_bound"] == "=":
            r, level = float(f["ratio"]), f["ratio_level"]
            gap = abs(_num(f[f"mac_to_{level}"]) - _num(f[f"vanilla_to_{level}"]))
            if gap <= int(f["budget"]) / RECORD_POINTS:  # within one record of each other: no order to tell
                faster["tie"].append(f"{f['map']} ({int(level)}% of J*)")
                continue
            who, x = ("MAC", r) if r >= 1 else ("vanilla", 1 / r)
            faster[who].append(f"{f['map']} ({x:.2g}× at {level}% of J*)")
    for who in ("vanilla", "MAC"):
        if faster[who]:
            parts.append(f"the best {who} gets there sooner on {_join(faster[who])}")
    if faster["tie"]:
        parts.append(f"both get there within one record of each other on {_join(faster['tie'])}")
    for bound, who in (("<", "vanilla"), (">", "MAC")):
        only = [f for f in rows if f["ratio_bound"] == bound]
        for level in ("90", "50"):
            grids = [
                f"{f['map']} ({_pm(f, 'mac')} vs {_pm(f, 'vanilla')} J*)" for f in only if f["ratio_level"] == level
            ]
            if grids:
                parts.append(f"only {who} reaches {int(level) / 100:g} J* on {_join(grids)}")
    neither = [f for f in rows if f["ratio_bound"] not in ("=", "<", ">")]
    if neither:
        items = [f"{f['map']} ({_pm(f, 'mac')} vs {_pm(f, 'vanilla')} J*, {f['verdict']})" for f in neither]
        parts.append(f"neither reaches 0.5 J* on {_join(items)}")
    return "; ".join(parts) + f"; verdicts on the final J/J*: {_tally(rows)}"


def _uniform_ratio(grid: str) -> float:
    """J/J* of the uniform policy on a paper grid (what a learner that never sees a reward keeps)."""
    from mac_core.learning.config import TrainConfig

    return _uniform_ratio_of(TrainConfig(map=grid).grid_spec().to_json())


@functools.cache
def _uniform_ratio_of(spec_json: str) -> float:
    from mac_core.model.grid import GridSpec
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import exact

    mdp = TabularMDP.from_grid(GridSpec.from_json(spec_json))
    return exact.average_reward(mdp, exact.uniform_policy(mdp)) / exact.optimal_average_reward(mdp)[0]


def part_a_table(findings: list[dict], grid: str) -> str:
    rows = _rows(findings, "A", map=grid)
    if not rows:
        return ""
    budgets = _budgets(findings, grid)
    out = [
        f"**{grid}** (final J/J*, mean ± 95% t-interval over {rows[0]['seeds']} seeds; MAC {rows[0]['mac_setting']}, "
        f"vanilla {rows[0]['vanilla_setting']})\n",
        "| protocol | formulation | "
        + " | ".join(f"MAC @ {b:,} | vanilla @ {b:,} | verdict @ {b:,}" for b in budgets)
        + " |",
        "|" + "---|" * (2 + 3 * len(budgets)),
    ]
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
    return "\n".join(out) + "\n"


def regime_table(findings: list[dict], part: str = "B") -> str:
    rows = _rows(findings, part)
    if not rows:
        return ""
    out = [
        f"**Regime map{'' if part == 'B' else ', part ' + part}** ({int(rows[0]['budget']):,} samples per run; best "
        "setting and step size per method by the tuning run's area under J/J*; final J/J* as mean ± 95% t-interval, "
        f"samples to 0.9 / 0.5 J* as the median, over {rows[0]['seeds']} fresh seeds)\n",
        "| grid | τ_mix(uniform) | formulation | best MAC | best vanilla | MAC final | vanilla final | "
        "MAC to 0.9 / 0.5 J* | vanilla to 0.9 / 0.5 J* | vanilla/MAC | verdict |",
        "|" + "---|" * 11,
    ]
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


def markdown_tables(findings: list[dict]) -> str:
    """The findings as Markdown tables (part A per paper grid, the regime map, part B′)."""
    tables = [part_a_table(findings, g) for g in PAPER_GRIDS] + [regime_table(findings, p) for p in ("B", "B′")]
    return "\n".join(t for t in tables if t)


def _verdicts(findings: list[dict]) -> str:
    ep = FORMULATIONS["episodes"]["episode_length"]
    restart_b = _rows(findings, "B", formulation="restart")
    restart_b3 = _rows(findings, "B′", formulation="restart")
    out = ["## Verdicts, formulation by formulation", ""]

    paper_c = _cells(findings, "paper", "continue")
    fair_c = _cells(findings, "fair", "continue")
    b_c = _rows(findings, "B", formulation="continue")
    out.append(
        f"- **Continue (the paper's formulation): {_heading(paper_c + fair_c)}.** With Algorithm 1 as written "
        f"(protocol `paper`), the paper's own grids, step sizes, T_max and budgets: {'; '.join(map(_cell, paper_c))}. "
        f"With each method at its own best step size (`fair`): {'; '.join(map(_cell, fair_c))}. On the regime map "
        f"({_short(int(b_c[0]['budget']))} samples per run): {_regime_summary(b_c)}."
    )
    paper_e = _cells(findings, "paper", "episodes")
    fair_e = _cells(findings, "fair", "episodes")
    b_e = _rows(findings, "B", formulation="episodes")
    out.append(
        f"- **Episodes of {ep} (the authors' code): {_heading(paper_e + fair_e)}.** Protocol `paper`: "
        f"{'; '.join(map(_cell, paper_e))}. `fair`: {'; '.join(map(_cell, fair_e))}. On the regime map: "
        f"{_regime_summary(b_e)}."
    )
    authors = _cells(findings, "authors-code", "continue") + _cells(findings, "authors-code", "episodes")
    fair_same = [
        _a(
            findings,
            f["map"],
            "fair",
            f["formulation"],
            1 if f is _a(findings, f["map"], "authors-code", f["formulation"], 1) else 5,
        )
        for f in authors
    ]
    text = (
        f"- **The authors' optimisers (protocol `authors-code`: AdaGrad for MAC, plain SGD for vanilla): "
        f"{_heading(authors)}.** Continue: {'; '.join(map(_cell, authors[: len(authors) // 2]))}. Episodes: "
        f"{'; '.join(map(_cell, authors[len(authors) // 2 :]))}. Under `fair` (SGD for both) the same cells read: "
        f"{_tally([f for f in fair_same if f])}."
    )
    if any(f["verdict"] == "MAC ahead" for f in authors) and not any(
        f and f["verdict"] == "MAC ahead" for f in fair_same
    ):
        text += (
            " Where MAC leads, the lead comes with the optimiser (AdaGrad's large first steps that then shrink), "
            "not with MLMC: with one optimiser for both it is gone."
        )
    out.append(text)

    restart_a = [f for f in _rows(findings, "A", formulation="restart")]
    text = "- **Restart (every rollout at S): " + (
        "MLMC pays, once T_max reaches the reward.** "
        if any(f["verdict"] == "MAC ahead" for f in restart_b + restart_b3)
        else "no edge for MAC.** "
    )
    far = [g for g, (t_max, _, _) in PAPER_GRIDS.items() if (_distance(g) or 0) > t_max]
    if far:
        text += (
            f"At the paper's T_max ({_join([f'{PAPER_GRIDS[g][0]} on {_grid(g)}' for g in far])}) no rollout "
            f"reaches the goal, {_join([str(_distance(g)) for g in far])} steps from S. "
        )
    uniform = {g: _uniform_ratio(g) for g in far}
    stuck = [
        g
        for g in far
        if all(
            f["verdict"] == VERDICTS[2]
            and abs(float(f["mac_final"]) - uniform[g]) < 0.0005
            and abs(float(f["vanilla_final"]) - uniform[g]) < 0.0005
            for f in restart_a
            if f["map"] == g
        )
    ]
    if stuck:
        values = _join([f"{uniform[g]:.3f} J* on {_grid(g)}" for g in stuck])
        text += f"Both methods stay at the uniform policy's J ({values}) in every protocol and at both budgets. "
    text += (
        f"With T_max free (the regime map, {_short(int(restart_b[0]['budget']))} samples per run): "
        f"{_regime_summary(restart_b)}. At {_short(int(restart_b3[0]['budget']))} samples per run (part B′): "
        f"{_regime_summary(restart_b3)}."
        if restart_b and restart_b3
        else ""
    )
    out.append(text)

    b = _rows(findings, "B")
    slow = [
        g
        for g in dict.fromkeys(f["map"] for f in b)
        if all(not math.isfinite(_num(f["mac_to_50"])) for f in b if f["map"] == g)
    ]
    if slow:
        tau = min(float(f["tau_mix_uniform"]) for f in b if f["map"] in slow)
        learnt = [f for f in b if f["map"] in slow and math.isfinite(_num(f["vanilla_to_50"]))]
        exceptions = (
            _join(
                [
                    f"vanilla {f['vanilla_setting']} on {f['map']} under *{f['formulation']}* ({float(f['vanilla_final']):.3f} "
                    f"J*)"
                    for f in learnt
                ]
            )
            if learnt
            else "none"
        )
        out.append(
            f"- **Slow grids: the budget runs out first.** At {_short(int(b[0]['budget']))} samples per run, MAC "
            f"reaches 0.5 J* in no formulation on {_join(slow)} (τ_mix of the uniform policy from {tau:.0f}); "
            f"the runs there that reach 0.5 J*: {exceptions}. On these grids the regime map holds bounds, not ratios."
        )
    return "\n".join(out) + "\n"


def _distance(grid: str) -> int | None:
    from mac_core.learning.config import TrainConfig

    return TrainConfig(map=grid).grid_spec().shortest_path()


def _short_answer(findings: list[dict]) -> str:
    ep = FORMULATIONS["episodes"]["episode_length"]
    words = {
        "continue": "with rollouts that *continue* the chain (the paper's formulation)",
        "episodes": f"with the authors' episodes of {ep} samples",
        "restart": "when *every rollout restarts at S*",
    }
    tallies = [f"{words[form]}: {_tally([f for f in findings if f['formulation'] == form])}" for form in words]
    sooner = [
        f
        for f in findings
        if f["part"] in ("B", "B′")
        and (f["ratio_bound"] == ">" or (f["ratio_bound"] == "=" and float(f["ratio"]) >= 1))
    ]
    where = _join(
        [f"{_grid(f['map'])} under *{f['formulation']}* at {_short(int(f['budget']))} samples per run" for f in sooner]
    )
    return (
        "**Short answer.** MAC's edge depends on one line of Algorithm 1 — where a rollout starts. Verdicts over all "
        f"findings: {'; '.join(tallies)}. A fixed rollout of N steps that starts at S never sees a reward more "
        "than N steps from S, while MLMC's geometric tail does, at a cost of about log₂T_max samples per estimate. "
        + (f"MAC reaches 0.9 J* before the best vanilla only on {where}." if sooner else "")
    )


def _what_was_run(findings: list[dict]) -> str:
    from mac_core.experiments import study
    from mac_core.experiments.protocols import PAPER_STEP
    from mac_core.experiments.sweep import RECORD_POINTS

    ep = FORMULATIONS["episodes"]["episode_length"]
    grids_a = _join(
        [f"{_grid(g)} (T_max {t}, vanilla N {n}, {_short(b)} samples)" for g, (t, n, b) in PAPER_GRIDS.items()]
    )
    taus = [float(f["tau_mix_uniform"]) for f in _rows(findings, "B")]
    seeds = f"{study.SEEDS_A[0]}–{study.SEEDS_A[-1]}"
    steps = _join([f"{PAPER_STEP[g]:g} on {_grid(g)}" for g in PAPER_GRIDS])
    return f"""## What was run

`python -m mac_core study --out study --findings mac_core/data/findings.csv` runs the plan
(`mac_core/experiments/study.py`) with the sweep engine (`mac_core/experiments/sweep.py`) and writes the
findings table; `python -m mac_core study --report-only` then writes this file and its figures from that table
without training. Every run: tabular softmax actor, tabular critic, constant step sizes, exact J recorded
{RECORD_POINTS} times per run; J/J* with J* by relative value iteration.

- **Formulations** (`rollout_start`, `episode_length`): *continue* — each rollout starts where the last ended
  (the paper); *episodes* — rollouts follow one another within an episode that ends at the goal or after {ep}
  samples, and a rollout is cut where its episode ends (the authors' `run_gridworld_env.py`); *restart* —
  every rollout starts at S.
- **Protocols** (`mac_core.learning.config.PROTOCOLS`): *paper* — Algorithm 1 as written (the unbiased level
  rule, SGD, the paper's step size for both methods: {steps}); *authors-code* — levels redrawn until
  2^j ≤ T_max, AdaGrad for MAC and SGD for vanilla, the paper's step sizes; *fair* — SGD for both, each
  method (and each T_max or N) at its own best step size from one grid of values, chosen on tuning seeds by
  the area under J/J*, reported on fresh seeds.
- **Part A, the paper's grids**: {grids_a}, × {len(PROTOCOL_NAMES)} protocols × {len(FORMULATION_NAMES)}
  formulations, at the paper's budget and {study.LONG_BUDGET}× it, {len(study.SEEDS_A)} fresh seeds ({seeds}); fair step sizes
  from {{{", ".join(f"{x:g}" for x in study.FAIR_LRS_A)}}}, tuned on seeds {_join([str(s) for s in study.TUNE_SEEDS])}
  at the paper's budget.
- **Part B, the regime map**: {len(study.REGIME_GRIDS)} grids whose τ_mix of the uniform policy spans
  {min(taus):,.0f} to {max(taus):,.0f} ({_join(list(study.REGIME_GRIDS))}), MAC with T_max ∈
  {{{", ".join(map(str, study.T_MAXES))}}} against vanilla with N ∈ {{{", ".join(map(str, study.VANILLA_NS))}}}, each
  setting at its best step size from {{{", ".join(f"{x:g}" for x in study.LRS_B)}}} (tuned on seed
  {_join([str(s) for s in study.TUNE_SEEDS_B])}), {len(study.SEEDS_B)} fresh seeds, {_short(study.BUDGET_B)} samples
  per run, in each formulation. "Best MAC" and "best vanilla" are the settings with the highest tuning area
  under J/J*.
- **Part B′**: part B's restart formulation again at {_short(study.REGIME_RESTART_BUDGET)} samples per run
  (same grids, settings, step sizes and seeds).
"""


def _cost() -> str:
    from mac_core.experiments import study

    size = study.plan_size(study.plan())
    runs, samples = sum(n for n, _ in size.values()), sum(s for _, s in size.values())
    parts = "; ".join(f"part {p}: {n:,} runs, {_short(s)} samples" for p, (n, s) in size.items())
    return (
        "## Cost\n\n"
        f"The plan is {_short(samples)} samples in {runs:,} runs ({parts}). Each sweep row records its run's wall "
        "time (`wall_time`); `python -m mac_core bench` gives the trainer's speed on a machine.\n"
    )


def _disagreement(findings: list[dict]) -> str:
    from mac_core.experiments.sweep import RECORD_POINTS

    first = []
    for g in PAPER_GRIDS:
        f = next(
            (
                f
                for f in (_a(findings, g, "paper", "continue", k) for k in (1, 5))
                if f and math.isfinite(_num(f["mac_to_90"])) and math.isfinite(_num(f["vanilla_to_90"]))
            ),
            None,
        )
        if f:
            lo, hi = sorted((_num(f["mac_to_90"]), _num(f["vanilla_to_90"])))
            first.append(
                f"on {_grid(g)} both methods first reach 0.9 J* at {_short(lo)}–{_short(hi)} samples (median over "
                f"seeds, records every {_short(int(f['budget']) / RECORD_POINTS)})"
            )
    level = _cells(findings, "paper", "continue") + _cells(findings, "fair", "continue")
    seeds = _rows(findings, "A")[0]["seeds"]
    early = [
        g
        for g in PAPER_GRIDS
        if any(
            f and f["verdict"] == "MAC ahead"
            for f in _cells(findings, "authors-code", "continue", (1,))
            + _cells(findings, "authors-code", "episodes", (1,))
            if f["map"] == g
        )
    ]
    looks = (
        f"Two things in the authors' code can make MAC look ahead at the paper's budget on {_join(map(_grid, early))}"
        ", and neither is MLMC: "
        if early
        else "Two things in the authors' code differ from Algorithm 1, and neither is MLMC: "
    )
    return f"""## Where and why we disagree with the paper

The paper reports MAC ahead of vanilla AC on both grids (its Figure 1). We reproduce its learning *rates*
({"; ".join(first)}) but not the gap: under the paper's formulation (continuing rollouts), its step sizes,
T_max and budgets, and again with each method at its best step size, the verdicts over {seeds} seeds are:
{_tally(level)}. {looks}the optimisers differ (AdaGrad for MAC, SGD for vanilla), and their logged reward is
1/steps-to-goal per episode, not the average reward. Where MLMC does help is the setting its motivation
describes best: when the chain cannot be followed (every estimate starts afresh at S), a fixed horizon N is
blind to rewards more than N steps away, while MLMC's random horizon reaches up to T_max at an average cost
of log₂T_max samples.
"""


def _threats(findings: list[dict], networks: list[dict] = ()) -> str:
    from mac_core.experiments import study

    b = _rows(findings, "B")
    networks_threat = (
        "- **Tabular, and networks in part A only.** Parts B and C are tabular (one logit per state-action, one "
        "value per state). Part A ran again with the authors' networks at "
        f"{networks_report.budgets(networks)}, on {networks_report.coverage(networks)} settings (see above; part N of `python -m mac_core study`, "
        "`--parts N` alone): function approximation couples states, and the regime map and the "
        "robustness comparison may read otherwise with it."
        if networks
        else "- **Tabular, not networks.** The authors' actor and critic are small MLPs on (row, col, goal row, goal "
        "col); ours are tabular (one logit per state-action, one value per state). Function approximation couples "
        "states, which may change how much a long rollout helps."
    )
    return f"""## Threats to validity

{networks_threat}
- **The average-reward tracker.** The authors track η with an exponential average of each rollout's mean
  reward; ours steps on the MLMC-combined (resp. averaged) f = r − η with the reward step size.
- **Their logged "reward" is 1/steps-to-goal per episode**, not a long-run average; we plot exact J(θ)/J*,
  which is what the theory speaks of. Curves in the two units are not comparable point for point.
- **Budgets.** Part B uses {_short(int(b[0]["budget"]))} samples per run: on the slowest grids neither method
  reaches 0.9 J*, and ratios there are taken at 0.5 J* or are bounds (▲/▼ in the figure).{_episodes_collapse(findings)}
- {episodes_cut()}
- **Step-size grids are coarse** ({len(study.LRS_B)} values in part B, {len(study.FAIR_LRS_A)} in part A), tuning
  uses {len(study.TUNE_SEEDS_B)} seed in part B, {len(study.TUNE_SEEDS)} in part A and {len(study.TUNE_SEEDS_C)} in part C, and the best setting is
  chosen by the area under J/J*, which rewards early progress as well as the final value. A finer grid could
  move individual ratios; it would not let a fixed N see rewards beyond N steps from S under *restart*.
- **Seeds.** {_rows(findings, "A")[0]["seeds"]} fresh seeds in part A, {b[0]["seeds"]} in part B; the 95%
  intervals are t-intervals over seeds. Verdicts say "{VERDICTS[2]}" whenever the intervals overlap.
- **Bit-reproducibility.** {_reproducible(findings)}
- **Collapse.** Large step sizes make some runs lock onto a loop with J ≈ 0; such runs are flagged
  (`collapsed_at`) and counted in the averages (they are part of what a step size does).
"""


def _episodes_collapse(findings: list[dict]) -> str:
    """Part C under episodes: where MAC's ratio is a bound, how many of its report runs collapsed."""
    bounds = [f for f in _rows(findings, "C") if f["formulation"] == "episodes" and f["ratio_bound"] == "<"]
    if not bounds:
        return ""
    collapsed, runs = sum(int(f["mac_collapsed"]) for f in bounds), sum(int(f["seeds"]) for f in bounds)
    return (
        f" In part C under *episodes*, MAC's best setting never reached 0.9 J* on {len(bounds)} of "
        f"{len({f['map'] for f in _rows(findings, 'C')})} grids, and {collapsed} of its {runs} runs there collapsed, "
        "so its ratios there are bounds, not a measure of its speed."
    )


def episodes_cut() -> str:
    """The *episodes* formulation's bias, as the probe `study.CUT_PROBE` measured it (a test runs it): one
    paragraph of markdown, for REPRODUCTION.md's threats and the Findings page."""
    from mac_core.experiments import study

    p = study.CUT_PROBE
    seeds = " and ".join(map(str, p["seeds"]))
    return (
        "**Episodes cut rollouts as the authors' code does, and that biases every rollout longer than one "
        "sample.** A rollout that reaches the goal (or the episode's time-out) ends there and is averaged over the "
        "n samples it has (`np.mean(rewards)` in the authors' `run_gridworld_env.py`; MAC's `cut_mlmc_weights`), "
        "so a rollout's weights depend on the actions it took: one that reaches the goal is shorter and its reward "
        "weighs more, and η tracks the mean over rollouts of each rollout's mean reward, not the reward per "
        f"sample. On {p['map']} (episodes of {p['episode_length']}, SGD at {p['lr']:g}, {p['budget']:,} samples, "
        f"seeds {seeds}), vanilla AC with N 2 and N 4 collapses (J below 1% of J*) as MAC with T_max 4 does, "
        "while N 1, never cut, ends above 0.95 J*; with a cut rollout's samples weighted 1/N each (summing to "
        "n/N), N 2 ends above 0.95 J* too, and so does MAC with T_max 4 when an episode ends at its time-out "
        "alone (the goal then cuts no rollout). Under *episodes*, the verdicts against MAC say as much about this "
        "averaging as about MLMC."
    )


def _reproducible(findings: list[dict]) -> str:
    heads = headlines(findings)
    runs, samples = headline_cost(findings)
    return (
        "Every row of the findings table comes from one run of the plan on this code's random stream, the runs' "
        "xoshiro256+ (docs/design.md §4.3): each finding's Open button trains the same runs on the same seeds, and "
        f"a test trains the {len(heads)} headline findings (the Findings page's; {runs:,} runs, {_short(samples)} "
        "samples) and finds their numbers. After a change to the learners, `python -m mac_core study "
        "--rerun-headlines` trains the headlines again on the new code."
    )


def reproduction(
    findings: list[dict], figure_dir: str = "docs/study", robust: list[dict] = (), networks: list[dict] = ()
) -> str:
    """REPRODUCTION.md: the verdicts, the plan, the tables and figures, the disagreement with the paper and the
    threats to validity. Every number in it is read from `findings`, from part C's robustness table `robust`,
    from the networks' part A beside the tabular one (`networks_report.pairs`) or from the study's plan."""
    from mac_core.experiments import study

    def img(stem: str, alt: str) -> str:
        return f"![{alt}]({figure_dir}/{stem}.png)"

    b3 = _rows(findings, "B′")
    b3_size = study.plan_size([s for s in study.plan() if s["part"] == "B′"]).get("B′", (0, 0))
    return _reflow(
        [
            "# Reproduction: does MLMC actor-critic beat vanilla actor-critic?",
            "",
            "Suttle et al. (ICML 2023) report that MAC, whose rollout length is random (2^j steps, level "
            "j ~ Geom(1/2), capped by T_max), learns faster than a vanilla actor-critic with a fixed rollout "
            "length on their 6×6 and 10×10 grids (their Figure 1). This study asks when that is true, with this "
            "project's tabular learners and *exact* average reward J(θ) (no estimate of the learning curve is "
            "involved: every point is J of the current policy, solved exactly). This file is written by "
            "`python -m mac_core study --report-only` from the findings table `mac_core/data/findings.csv`.",
            "",
            _short_answer(findings),
            "",
            _verdicts(findings),
            _what_was_run(findings),
            _cost(),
            "## Part A: the paper's grids",
            "",
            *(img(f"{g}-paper-budget", f"{_grid(g)} at the paper's budget") for g in PAPER_GRIDS),
            *(img(f"{g}-5x-budget", f"{_grid(g)} at {LONG_BUDGET}× the budget") for g in PAPER_GRIDS),
            "",
            *(part_a_table(findings, g) for g in PAPER_GRIDS),
            "## Part B: where MLMC pays",
            "",
            img("regime-map", "Regime map"),
            "",
            regime_table(findings, "B"),
            f"### Part B′: restart at {_short(int(b3[0]['budget']))} samples per run" if b3 else "",
            "",
            (
                f"Part B's restart formulation again at {_short(int(b3[0]['budget']))} samples per run (same grids, "
                f"settings, step sizes and seeds; {b3_size[0]:,} runs, {_short(b3_size[1])} samples; `study` runs it "
                f"with part B, into `OUT/{study.REGIME_DIRS['B′']}`): {_regime_summary(b3)}."
                if b3
                else ""
            ),
            "",
            img("regime-map-restart-3M", "Regime map, restart, part B′") if b3 else "",
            "",
            regime_table(findings, "B′"),
            *_part_c(findings, robust, img, figure_dir),
            networks_report.markdown_section(networks),
            _disagreement(findings),
            _threats(findings, networks),
        ]
    )


def _part_c(findings: list[dict], robust: list[dict], img, figure_dir: str) -> list[str]:
    """Part C's blocks of REPRODUCTION.md: its regime map (ratios, not bounds) and the robustness section."""
    from mac_core.experiments import study

    c = _rows(findings, "C")
    if not c:
        return []
    size = study.plan_size([s for s in study.plan() if s["part"] == "C"]).get("C", (0, 0))
    return [
        f"## Part C: a regime map that reaches answers ({_short(int(c[0]['budget']))} samples per run)",
        "",
        f"The paper's two grids and grids whose goal is five steps from S, so that a rollout from S reaches it in "
        f"every formulation, while the rooms behind a door (a side room, plain or sticky, or the three other rooms "
        f"of four-rooms) make the uniform policy's chain mix slowly: {_join(sorted({f['map'] for f in c}))}. "
        f"Every setting ran at every step size on the tuning seeds ({_join([str(s) for s in study.TUNE_SEEDS_C])}) "
        f"and the report seeds ({size[0]:,} runs, {_short(size[1])} samples; into `OUT/{study.REGIME_DIRS['C']}`); "
        "each method's best setting is chosen by its mean area under J/J* over the tuning seeds.",
        "",
        *(
            f"- *{form}*: {_regime_summary([f for f in c if f['formulation'] == form])}."
            for form in FORMULATION_NAMES
            if any(f["formulation"] == form for f in c)
        ),
        "",
        img("regime-map-reach", "Regime map on grids that reach answers"),
        "",
        regime_table(findings, "C"),
        robustness_report.markdown_section(robust, f"{figure_dir}/robustness.png"),
    ]


def _reflow(blocks: list[str], width: int = 110) -> str:
    """Join the blocks and wrap their prose paragraphs and bullets at `width` (headings, images and tables as
    they are)."""
    import re
    import textwrap

    out = []
    for block in "\n".join(blocks).split("\n\n"):
        lines = block.strip("\n").splitlines()
        if not lines:
            continue
        if lines[0].startswith(("#", "|", "![")) or any(line.startswith("|") for line in lines):
            out.append("\n".join(lines))
            continue
        items, current = [], []
        for line in lines:
            if line.startswith("- ") and current:
                items.append(" ".join(current))
                current = []
            current.append(line.strip())
        items.append(" ".join(current))
        # a code span is never broken: its spaces are held as U+0000 while wrapping
        items = [re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", "\0"), item) for item in items]
        filled = (
            textwrap.fill(item, width, subsequent_indent="  " if item.startswith("- ") else "", break_on_hyphens=False)
            for item in items
        )
        out.append("\n".join(filled).replace("\0", " "))
    return "\n\n".join(out) + "\n"


def write_figures(findings: list[dict], png_dir: str, robust: list[dict] = ()) -> list[str]:
    """The study's figures as PNG files in `png_dir` (plotly's `write_image`, which needs kaleido and a Chrome
    or Chromium); returns the paths written."""
    os.makedirs(png_dir, exist_ok=True)
    paths = []
    for name, fig in figures(findings, robust).items():
        paths.append(os.path.join(png_dir, f"{name}.png"))
        fig.write_image(paths[-1], **FIGURE_SIZE)
    return paths


def write_report(findings_path: str = FINDINGS_CSV, report_path: str = REPORT_MD, png_dir: str | None = None) -> dict:
    """`study --report-only`: REPRODUCTION.md (and, with `png_dir`, its figures) from a findings table, no
    training. Figure links in the markdown point at `png_dir` (default docs/study) relative to the report."""
    findings = read_findings(findings_path)
    if not findings:
        raise FileNotFoundError(f"--findings: no findings table at {findings_path}")
    robust = robustness.read_table(robustness_path(findings_path))
    networks = networks_report.pairs(findings, read_findings(networks_path(findings_path)))
    link_dir = os.path.relpath(os.path.abspath(png_dir or FIGURE_DIR), os.path.dirname(os.path.abspath(report_path)))
    text = reproduction(findings, link_dir.replace(os.sep, "/"), robust, networks)
    with open(report_path, "w", encoding="utf-8") as fh:
        fh.write(text)
    figures_written = write_figures(findings, png_dir, robust) if png_dir else []
    return {"report": report_path, "figures": figures_written}


def main(out: str, quick: bool = False, png_dir: str | None = None, findings_path: str | None = None, **kw) -> dict:
    """Run the study into `out`; write the findings table (default `out/findings.csv`), beside it part C's
    robustness table and part N's networks findings, `out/tables.md` and (with `png_dir`) the figures as PNG.
    Nothing is written outside `out` unless a path says so."""
    from mac_core.experiments.study import read_study_rows

    t0 = time.perf_counter()
    run_study(out, quick=quick, **kw)
    wall = time.perf_counter() - t0
    rows = read_study_rows(out)
    findings = summarise(rows["A"], rows["B"], rows["B′"], rows["C"], kw.get("features", "tabular"))
    findings_path = findings_path or os.path.join(out, "findings.csv")
    if findings:  # `out` holds tabular rows: a run of part N alone leaves the findings table as it is
        write_findings(findings, findings_path)
    if rows["C"]:
        robustness.write_table(robustness.summarise(rows["C"]), robustness_path(findings_path))
    networks = summarise(rows["N"], [], features=NETWORK_FEATURES[0])
    if networks:  # part A with the authors' networks, beside the findings table
        write_findings(networks, networks_path(findings_path))
    if findings:
        with open(os.path.join(out, "tables.md"), "w", encoding="utf-8") as fh:
            fh.write(markdown_tables(read_findings(findings_path)))
    if png_dir and findings:
        write_figures(read_findings(findings_path), png_dir, robustness.read_table(robustness_path(findings_path)))
    return {
        "wall_time": wall,
        "findings": len(findings),
        "findings_path": findings_path,
        "networks": len(networks),
        "networks_path": networks_path(findings_path),
    }


# -- the headlines again on this code -------------------------------------------------------------------------
def finding_key(row: dict) -> tuple:
    """What names a finding in the table: (part, grid, protocol, formulation, budget)."""
    return (row["part"], row["map"], row["protocol"], row["formulation"], int(row["budget"]))


def headline_cost(findings: list[dict]) -> tuple[int, int]:
    """(runs, samples) of training every headline again (each method × each seed at its budget)."""
    from mac_core.experiments.study import finding_runs, runs_cost

    return runs_cost([run for h in headlines(findings) for run in finding_runs(h)])


def rerun_headlines(out: str, findings_path: str = FINDINGS_CSV, progress: bool = True, log=print, **kw) -> dict:
    """`study --rerun-headlines`: train the runs behind every headline again on this code, with the study's
    settings, step sizes and seeds (sweep rows under `out`, resumable; `kw` as `run_sweep`: workers, pool,
    scheduler), and write their recomputed rows into the findings table at `findings_path`. A headline is
    picked by its numbers (`headlines`), so a recomputed row can hand its place to another: that one is rerun
    too, until the headlines are all recomputed rows. Every row's config is given the study's seeds.
    Returns {"runs", "samples", "changed": [(key, old row, new row)], "wall_time"}."""
    from mac_core.experiments.study import finding_runs, rerun_findings, runs_cost, with_study_seeds

    t0 = time.perf_counter()
    findings = [with_study_seeds(f) for f in read_findings(findings_path)]
    if not findings:
        raise FileNotFoundError(f"--findings: no findings table at {findings_path}")
    done: dict[tuple, dict] = {}
    total_runs = total_samples = 0
    changed = []
    while True:
        todo = [h for h in headlines(findings) if finding_key(h) not in done]
        if not todo:
            break
        runs, samples = runs_cost([run for h in todo for run in finding_runs(h)])
        log(
            f"findings: {len(todo)} headline(s) again: {runs:,} runs, {samples:,} samples (runs already in "
            f"{os.path.join(out, 'sweep.csv')} are not trained again)"
        )
        total_runs, total_samples = total_runs + runs, total_samples + samples
        for old, new in zip(todo, rerun_findings(todo, out, progress=progress, **kw), strict=True):
            new = {k: str(v) for k, v in new.items()}
            done[finding_key(old)] = new
            findings = [new if finding_key(f) == finding_key(old) else f for f in findings]
            changed.append((finding_key(old), old, new))
    write_findings(findings, findings_path)
    return {"runs": total_runs, "samples": total_samples, "changed": changed, "wall_time": time.perf_counter() - t0}
