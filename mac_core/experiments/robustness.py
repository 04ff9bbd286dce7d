"""Robustness to an unknown mixing time: one setting for every grid, against each grid's best.

MAC's selling point is that one T_max serves chains that mix fast or slowly, where a fixed rollout N must be
tuned to each chain. This module reads sweep rows in which every setting (T_max for MAC, N for vanilla) ran at
every step size on every grid, and asks, per formulation, what each *fixed* (setting, step size) costs when it
is used everywhere:

- **slowdown on a grid**: the setting's samples to 0.9 J* (geometric mean over the report seeds) divided by
  the best such figure of the same method on that grid (any setting, any step size). A seed that never gets
  there counts at the budget, and the slowdown is then a lower bound (counted in `bounds`). Where no setting
  of the method gets there, final J/J* decides: the best final over the setting's final.
- **worst** and **geometric mean** of the slowdowns over the grids.
- **against either method** (`*_vs_any`): the same, with the best of *both* methods on each grid as the
  reference, so that MAC's and vanilla's fixed settings can be compared with each other.

The intervals are over seeds: each report seed's own slowdowns give a geometric mean over the grids, and a 95%
t-interval of their logarithms is taken back to a ratio. The setting each method would be given without
knowing τ_mix is chosen on the tuning seeds only (the least worst-case slowdown there), then judged on the
report seeds.
"""

from __future__ import annotations

import csv
import math
import os
from collections import defaultdict

import numpy as np

from .stats import Interval, ahead, t_interval

ROBUSTNESS_COLUMNS = (
    "method",
    "formulation",
    "setting",
    "lr",
    "grids",
    "worst_slowdown",
    "worst_grid",
    "geomean_slowdown",
    "geomean_low",
    "geomean_high",
    "worst_vs_any",
    "geomean_vs_any",
    "geomean_vs_any_low",
    "geomean_vs_any_high",
    "reached",
    "bounds",
    "seeds",
    "chosen",
)
"""Columns of robustness.csv: one row per method × formulation × fixed (setting, step size)."""

REACH = "samples_to_90"


def _formulation(row: dict) -> str:
    if row["rollout_start"] == "restart":
        return "restart"
    return "episodes" if int(row["episode_length"]) > 0 else "continue"


def _setting(row: dict) -> str:
    return f"T_max {row['t_max']}" if row["method"] == "mac" else f"N {row['vanilla_rollout']}"


def _samples(row: dict) -> float:
    x = row[REACH]
    return math.inf if x in ("", "inf", None) else float(x)


class _Cell:
    """One (method, setting, lr) on one grid and formulation: its seeds' samples to 0.9 J* and finals."""

    def __init__(self):
        self.samples: dict[int, float] = {}
        self.finals: dict[int, float] = {}

    @property
    def median(self) -> float:
        return float(np.median(list(self.samples.values()))) if self.samples else math.inf

    @property
    def final(self) -> float:
        return float(np.mean(list(self.finals.values()))) if self.finals else 0.0


def _cells(rows: list[dict], phase: str) -> dict:
    """{(formulation, grid): {(method, setting, lr): _Cell}} of the rows of one phase."""
    out: dict = defaultdict(lambda: defaultdict(_Cell))
    for r in rows:
        if r["phase"] != phase:
            continue
        cell = out[(_formulation(r), r["map"])][(r["method"], _setting(r), float(r["lr_actor"]))]
        seed = int(r["seed"])
        cell.samples[seed] = _samples(r)
        final = r["final_j_ratio"]
        cell.finals[seed] = float(final) if final not in ("", "nan") and math.isfinite(float(final)) else 0.0
    return out


def _typical(cell: _Cell, budget: float) -> float:
    """The geometric mean over seeds of the samples to 0.9 J*, a seed that never got there counted at the
    budget (inf when no seed got there)."""
    if not any(math.isfinite(x) for x in cell.samples.values()):
        return math.inf
    return math.exp(float(np.mean([math.log(min(x, budget)) for x in cell.samples.values()])))


def _reference(cells: dict, methods: tuple[str, ...], budget: float) -> tuple[float, float]:
    """(best typical samples to 0.9 J*, best mean final J/J*) over the cells of `methods`: the grid's best."""
    chosen = [c for (m, _, _), c in cells.items() if m in methods]
    best = min((_typical(c, budget) for c in chosen), default=math.inf)
    return best, max((c.final for c in chosen), default=0.0)


def _slowdown(cell: _Cell, best: float, best_final: float, budget: float, seed: int) -> tuple[float, bool]:
    """(one seed's slowdown, whether it is a lower bound) against the reference (best samples, best final)."""
    if math.isfinite(best):
        samples = cell.samples.get(seed, math.inf)
        return (samples / best, False) if math.isfinite(samples) else (budget / best, True)
    return max(best_final, 1e-3) / max(cell.finals.get(seed, 0.0), 1e-3), False  # finals ≤ 0: a tie at 1


def table(rows: list[dict], phase: str = "report") -> list[dict]:
    """The robustness table of the sweep rows of `phase` (every column of `ROBUSTNESS_COLUMNS` but `chosen`).

    A setting's slowdown on a grid is the geometric mean over seeds of each seed's slowdown; its geometric mean
    over grids is the mean over seeds of each seed's log-mean over grids, whose t-interval gives the 95%
    interval."""
    by_place = _cells(rows, phase)
    budgets = {(_formulation(r), r["map"]): float(r["budget"]) for r in rows if r["phase"] == phase}
    out = []
    for form in ("continue", "episodes", "restart"):
        places = sorted(g for f, g in by_place if f == form)
        keys = sorted({k for g in places for k in by_place[(form, g)]})
        for method, setting, lr in keys:
            cells = [by_place[(form, g)].get((method, setting, lr)) for g in places]
            if any(c is None for c in cells):
                continue  # a setting that did not run on every grid
            logs = {"own": [], "any": []}  # per grid: {seed: log slowdown}
            bounds = 0
            for g, cell in zip(places, cells, strict=True):
                others, budget = by_place[(form, g)], budgets[(form, g)]
                for name, methods in (("own", (method,)), ("any", ("mac", "vanilla"))):
                    ref = _reference(others, methods, budget)
                    per_seed = {k: _slowdown(cell, *ref, budget, k) for k in cell.samples}
                    logs[name].append({k: math.log(x) for k, (x, _) in per_seed.items()})
                    bounds += name == "own" and any(b for _, b in per_seed.values())
            row = {"method": method, "formulation": form, "setting": setting, "lr": lr, "grids": len(places)}
            for name, prefix in (("own", "slowdown"), ("any", "vs_any")):
                per_grid = [math.exp(np.mean(list(d.values()))) for d in logs[name]]
                worst = int(np.argmax(per_grid))
                seeds = set.intersection(*(set(d) for d in logs[name]))
                i = t_interval([np.mean([d[k] for d in logs[name]]) for k in sorted(seeds)])
                key = "geomean" if name == "own" else "geomean_vs_any"
                row[f"worst_{prefix}"] = per_grid[worst]
                row[key], row[f"{key}_low"], row[f"{key}_high"] = (math.exp(x) for x in (i.mean, i.low, i.high))
                if name == "own":
                    row["worst_grid"] = places[worst]
            row["geomean_slowdown"] = row.pop("geomean")
            row.update(reached=sum(math.isfinite(c.median) for c in cells), bounds=bounds, seeds=len(seeds))
            out.append(row)
    return out


def choose(tuning: list[dict]) -> dict[tuple[str, str], tuple[str, float]]:
    """{(method, formulation): (setting, lr)} that a user who does not know τ_mix would be given: the least
    worst-case slowdown on the tuning seeds (then the least geometric mean)."""
    best = {}
    for row in tuning:
        key = (row["method"], row["formulation"])
        score = (row["worst_slowdown"], row["geomean_slowdown"])
        if key not in best or score < best[key][0]:
            best[key] = (score, (row["setting"], row["lr"]))
    return {k: v for k, (_, v) in best.items()}


def summarise(rows: list[dict]) -> list[dict]:
    """The rows of robustness.csv: the report seeds' table, the tuning seeds' choice marked in `chosen`."""
    report = table(rows, "report")
    picks = choose(table(rows, "tune"))
    for row in report:
        row["chosen"] = "yes" if picks.get((row["method"], row["formulation"])) == (row["setting"], row["lr"]) else ""
    return report


def safer(robust: list[dict], formulation: str) -> dict | None:
    """The verdict for a formulation: the chosen MAC and vanilla settings' geometric-mean slowdown against the
    best of either method, with their intervals over seeds; "mac" / "vanilla" when one interval lies wholly
    below the other's, else "none"."""
    chosen = {r["method"]: r for r in robust if r["formulation"] == formulation and r["chosen"] == "yes"}
    if set(chosen) != {"mac", "vanilla"}:
        return None

    def log_interval(r: dict) -> Interval:  # lower slowdown is better: compare the negated logarithms
        low, high = math.log(float(r["geomean_vs_any_low"])), math.log(float(r["geomean_vs_any_high"]))
        return Interval(-(low + high) / 2, (high - low) / 2, int(r["seeds"]))

    outcome = {"a": "mac", "b": "vanilla", "none": "none"}[
        ahead(log_interval(chosen["mac"]), log_interval(chosen["vanilla"]))
    ]
    return {"formulation": formulation, "outcome": outcome, "mac": chosen["mac"], "vanilla": chosen["vanilla"]}


def write_table(robust: list[dict], path: str) -> None:
    """robustness.csv: `ROBUSTNESS_COLUMNS`, ratios to 4 significant digits."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=ROBUSTNESS_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for row in robust:
            w.writerow({k: f"{row[k]:.4g}" if isinstance(row[k], float) else row[k] for k in ROBUSTNESS_COLUMNS})


def read_table(path: str) -> list[dict]:
    """robustness.csv as dicts of strings ([] if it has not been made)."""
    if not os.path.exists(path):
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))
