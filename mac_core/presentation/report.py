"""One self-contained HTML report of an experiment: the verdict, the final numbers, the figures, the config
and the command that reruns it. Opens offline (plotly's JavaScript is inlined, nothing is fetched).

The Train page's "Download report" and `python -m mac_core train` / `reproduce` all write it with `report_html`.
"""

from __future__ import annotations

import html
import math
import re
import shlex
from dataclasses import fields

import numpy as np
import plotly.graph_objects as go

from mac_core.experiments.stats import t_interval
from mac_core.experiments.verdict import RULE, verdict
from mac_core.learning.config import TrainConfig
from mac_core.model.grid import PRESETS
from mac_core.model.mdp import TabularMDP

from . import figures, why


def rerun_command(config: TrainConfig) -> str:
    """`python -m mac_core train ...` with every option that differs from the defaults (shell-quoted)."""
    defaults = TrainConfig()
    parts = ["python", "-m", "mac_core", "train"]
    for f in sorted(fields(TrainConfig), key=lambda f: f.name != "map"):  # the grid first, then field order
        value, default = getattr(config, f.name), getattr(defaults, f.name)
        if f.name == "map":
            spec = config.grid_spec()
            preset = next((name for name, p in PRESETS.items() if p == spec), None)
            if spec != defaults.grid_spec():
                parts += ["--map", preset or "\n".join(spec.rows)]
        elif f.name == "seeds":
            if value != default:
                parts += ["--seeds", *(str(s) for s in value)]
        elif value != default:
            parts += ["--" + f.name.replace("_", "-"), str(value)]
    return " ".join(shlex.quote(p) for p in parts)


def _grid_note(config: TrainConfig) -> str:
    spec = config.grid_spec()
    if any(p == spec for p in PRESETS.values()):
        return ""
    base = type(spec)(rows=spec.rows)
    extra = [
        f"{k} = {getattr(spec, k):g}"
        for k in ("slip", "goal_reward", "trap_reward", "stick")
        if getattr(spec, k) != getattr(base, k)
    ]
    if not extra:
        return ""
    return (
        f"The grid's {', '.join(extra)} are not command-line options: to rerun it exactly, load the config "
        "below with <code>TrainConfig.from_json</code> and call <code>mac_core.train</code>."
    )


def _still_training(results, t: dict) -> bool:
    """Some run has neither reached the budget nor stopped (a report of a partial experiment)."""
    stopped = _stopped(results)
    for m in results.config.methods:
        for s in results.config.seeds:
            sel = (t["method"] == m) & (t["seed"] == s)
            if (m, s) not in stopped and (not sel.any() or t["samples"][sel].max() < results.config.budget):
                return True
    return False


def _stopped(results) -> set[tuple[str, int]]:
    out = set()
    for key, reason in results.stops.items():
        if reason:
            method, seed = key.split("/")
            out.add((method, int(seed)))
    return out


def _finals(table: dict, method: str, metric: str) -> np.ndarray:
    """The last recorded value of `metric` of each seed of `method` (finite values only)."""
    m = table["method"] == method
    out = []
    for s in np.unique(table["seed"][m]):
        v = table[metric][m & (table["seed"] == s)]
        if len(v) and math.isfinite(v[-1]):
            out.append(float(v[-1]))
    return np.asarray(out)


def _mean_interval(values: np.ndarray, digits: int = 4, bounds: tuple[float, float] | None = None) -> str:
    """ "mean ± half-width"; where the t interval passes `bounds` (the values the quantity can take), the
    interval clipped to them, written "mean (low to high)"."""
    if len(values) == 0:
        return "–"
    i = t_interval(np.clip(values, *bounds) if bounds is not None else values, bounds)
    if not i.has_interval:
        return f"{i.mean:.{digits}g} (one seed)"
    if i.clipped:
        return f"{i.mean:.{digits}g} ({i.low:.{digits}g} to {i.high:.{digits}g})"
    return f"{i.mean:.{digits}g} ± {i.half:.2g}"


def _j_bounds(results) -> tuple[float, float]:
    """[the least average reward of any policy, J*]: the values J can take (unbounded where not known)."""
    j_min = results.j_min
    floor = j_min if j_min is not None and math.isfinite(j_min) else -math.inf
    ceiling = results.j_star if math.isfinite(results.j_star) else math.inf
    return min(floor, ceiling), ceiling


def final_rows(results) -> list[dict[str, str]]:
    """The final-numbers table: one row per method (mean ± 95% half-width over seeds of each last record,
    clipped to the values each quantity can take)."""
    t = results.table()
    lo, hi = _j_bounds(results)
    rows = []
    for method in figures.methods_in(t):
        rows.append(
            {
                "method": figures.LABELS[method],
                "seeds": str(len(_finals(t, method, "J"))),
                "final J(θ)": _mean_interval(_finals(t, method, "J"), bounds=(lo, hi)),
                "final J/J*": _mean_interval(
                    _finals(t, method, "J") / results.j_star, 3, (lo / results.j_star, hi / results.j_star)
                )
                if results.j_star > 0
                else "–",
                "final ‖∇J(θ)‖": _mean_interval(_finals(t, method, "grad_norm"), 3, (0.0, math.inf)),
                "final critic error": _mean_interval(_finals(t, method, "critic_error"), 3, (0.0, math.inf)),
                "final τ_mix(θ)": _mean_interval(_finals(t, method, "tau_mix"), 3, (0.0, math.inf)),
            }
        )
    return rows


def seed_rows(v) -> list[dict[str, str]]:
    """Each seed's value in the verdict `v` (the values its means and intervals are of): one row per method,
    one column per seed ("stopped" for a run that stopped before the verdict's sample count)."""
    seeds = sorted({s for _, s in v.seeds})
    rows = []
    for method in ("mac", "vanilla"):
        if not any(m == method for m, _ in v.seeds):
            continue
        row = {f"{v.unit} at {v.samples:,} samples": figures.LABELS[method]}
        for s in seeds:
            value = v.seeds.get((method, s))
            if value is None:
                row[f"seed {s}"] = "–"
            elif math.isnan(value):
                row[f"seed {s}"] = "stopped"
            else:
                row[f"seed {s}"] = f"{value:.3f}" if v.unit == "J/J*" else f"{value:.4g}"
        rows.append(row)
    return rows


def seed_markdown(v) -> str:
    """`seed_rows(v)` as a Markdown table (the Train page shows it under the verdict)."""
    rows = seed_rows(v)
    if not rows:
        return ""
    head = list(rows[0])
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(":--" if i == 0 else "--:" for i in range(len(head))) + "|"]
    lines += ["| " + " | ".join(r[k] for k in head) + " |" for r in rows]
    return "\n".join(lines)


def _md(text: str) -> str:
    """Escape, then render **bold**."""
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(text))


def _table(rows: list[dict[str, str]]) -> str:
    if not rows:
        return "<p>No records.</p>"
    head = "".join(f"<th>{html.escape(k)}</th>" for k in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in r.values()) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2rem auto; max-width: 1100px;
       color: #1F2328; padding: 0 1rem; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.25rem; margin-top: 2rem; }
table { border-collapse: collapse; margin: 0.5rem 0; } th, td { border: 1px solid #ccc; padding: 0.3rem 0.6rem; }
th { background: #F4F5F7; text-align: left; } td { font-variant-numeric: tabular-nums; }
pre { background: #F4F5F7; padding: 0.8rem; overflow-x: auto; white-space: pre-wrap; }
.verdict { font-size: 1.2rem; font-weight: bold; } .rule { color: #444; }
"""


def report_html(results, title: str = "MAC vs vanilla actor-critic") -> str:
    """The report of `results` (a `trainer.Results`, finished or partial) as one HTML document."""
    import plotly.offline

    t = results.table()
    config = results.config
    v = verdict(t, results.j_star, _stopped(results), results.j_min, running=_still_training(results, t))
    if v is None:
        verdict_html = "<p>No records yet.</p>"
    else:
        lines = "".join(
            f"<li>{html.escape(figures.LABELS[m])}: {v.unit} = {html.escape(e.text())}</li>"
            for m, e in v.estimates.items()
        )
        because = why.why(config, TabularMDP.from_grid(config.grid_spec()), v, t, results.j_star)
        verdict_html = (
            f'<p class="verdict">Verdict at {v.samples:,} samples per run: {html.escape(v.sentence)}.</p>'
            f'<ul>{lines}</ul><p class="why"><b>Why.</b> {html.escape(because)}</p><p class="rule">{_md(RULE)}</p>'
            f"<p>Each seed's value, the values the means and intervals above are of:</p>{_table(seed_rows(v))}"
        )
    stops = [f"{k}: {r}" for k, r in results.stops.items() if r]
    stops_html = "".join(f"<li>{html.escape(s)}</li>" for s in stops)
    plot_config = {"displaylogo": False, "responsive": True}
    charts = "".join(
        go.Figure(fig.to_dict())
        .update_layout(template="plotly_white")  # validated, styled without the app
        .to_html(full_html=False, include_plotlyjs=False, config=plot_config)
        for fig in (
            figures.learning_figure(t, results.j_star, j_min=_j_bounds(results)[0], stopped=_stopped(results)),
            figures.metrics_panel(t, stopped=_stopped(results)),
        )
    )
    spec = config.grid_spec()
    grid_name = spec.name or next((n for n, p in PRESETS.items() if p == spec), "") or "custom"
    note = _grid_note(config)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{_CSS}</style>
<script type="text/javascript">{plotly.offline.get_plotlyjs()}</script>
</head><body>
<h1>{html.escape(title)}</h1>
<p>Grid <b>{html.escape(grid_name)}</b> ({spec.shape[0]}×{spec.shape[1]}), {len(config.methods)} method(s) ×
{len(config.seeds)} seed(s), {config.budget:,} samples per run; optimum J* = {results.j_star:.6g}.</p>
<h2>Verdict</h2>
{verdict_html}
<h2>Final numbers</h2>
<p>Each run's last record; mean ± the 95% Student t half-width over seeds, or, where that interval would
pass the values the quantity can take (J outside [the least J of any policy, J*], a norm or τ_mix below 0),
the interval clipped to them, written "low to high".</p>
{_table(final_rows(results))}
{f"<p>Stopped early:</p><ul>{stops_html}</ul>" if stops else ""}
<h2>Figures</h2>
{charts}
<h2>Rerun it</h2>
<pre>{html.escape(rerun_command(config))}</pre>
{f"<p>{note}</p>" if note else ""}
<h2>Config</h2>
<pre>{html.escape(config.to_json())}</pre>
<h2>The grid</h2>
<pre>{html.escape(chr(10).join(spec.rows))}</pre>
<p>Made with MAC Lab (<code>mac_core</code>): exact J, ∇J and τ_mix from the model, never estimated.</p>
</body></html>
"""


def write_report(results, path, title: str = "MAC vs vanilla actor-critic") -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(report_html(results, title))
