"""Part A with the authors' networks beside part A with tabular learners: does function approximation change
the verdicts? For the Findings page and REPRODUCTION.md.

The networks' findings table (`mac_core.experiments.study.NETWORK_FINDINGS_CSV`, written beside the findings
table by the study's part N, e.g. `python -m mac_core study --parts N --findings mac_core/data/findings.csv`) has part A's
rows at the paper's budget and at `study.LONG_BUDGET` times it; each is paired with the tabular row of the same
grid, protocol, formulation and budget in the study's findings table.
"""

from __future__ import annotations

import functools

from mac_core.experiments import study
from mac_core.experiments.stats import Interval
from mac_core.experiments.study import VERDICTS

PROTOCOL_ORDER = study.PROTOCOL_NAMES
FORMULATION_ORDER = study.FORMULATION_NAMES


def key(row: dict) -> tuple:
    """What pairs a networks' finding with its tabular twin: (grid, protocol, formulation, budget)."""
    return (row["map"], row["protocol"], row["formulation"], int(row["budget"]))


def pairs(tabular: list[dict], networks: list[dict]) -> list[dict]:
    """One dict per networks' part A finding that has a tabular twin: the key, both verdicts, the networks' means
    and half-widths, their collapse counts, seeds and config (what Open trains); ordered by grid, budget,
    protocol and formulation."""
    twins = {key(r): r for r in tabular if r["part"] == "A"}
    out = []
    for net in (r for r in networks if r["part"] == "A"):
        tab = twins.get(key(net))
        if tab is None:
            continue
        out.append(
            {
                "map": net["map"],
                "protocol": net["protocol"],
                "formulation": net["formulation"],
                "budget": int(net["budget"]),
                "seeds": int(net["seeds"]),
                "tabular_verdict": tab["verdict"],
                "network_verdict": net["verdict"],
                **{f"{m}_{k}": float(net[f"{m}_{k}"]) for m in ("mac", "vanilla") for k in ("final", "final_ci")},
                **{f"{m}_collapsed": int(net[f"{m}_collapsed"]) for m in ("mac", "vanilla")},
                "config": net["config"],
            }
        )
    order = lambda p: (  # noqa: E731
        p["map"],
        p["budget"],
        PROTOCOL_ORDER.index(p["protocol"]),
        FORMULATION_ORDER.index(p["formulation"]),
    )
    return sorted(out, key=order)


def summary(ps: list[dict]) -> dict:
    """Counts over the pairs: settings, each networks' verdict, verdicts that differ from the tabular ones, and
    collapsed runs of each method out of its runs."""
    runs = sum(p["seeds"] for p in ps)
    return {
        "settings": len(ps),
        "verdicts": {v: sum(p["network_verdict"] == v for p in ps) for v in VERDICTS},
        "changed": [p for p in ps if p["network_verdict"] != p["tabular_verdict"]],
        "runs": runs,
        "collapsed": {m: sum(p[f"{m}_collapsed"] for p in ps) for m in ("mac", "vanilla")},
    }


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def verdict_sentence(ps: list[dict]) -> str:
    """The networks' verdict in one paragraph (markdown), every number counted from the pairs."""
    if not ps:
        return "The networks' part A has not been run (no networks' findings table)."
    s = summary(ps)
    mac, vanilla, none = (s["verdicts"][v] for v in VERDICTS)
    seeds = sorted({p["seeds"] for p in ps})
    return (
        f"**With the authors' networks, MAC is ahead in {mac} of the {s['settings']} part A settings run with "
        f"them** (grid × protocol × formulation at {budgets(ps)}, {'/'.join(map(str, seeds))} seeds each: "
        f"{coverage(ps)}); "
        f"vanilla AC is ahead in {vanilla} and there is no clear difference in {none}. The verdict differs from the "
        f"tabular learners' in {_count(len(s['changed']), 'setting')} of {s['settings']}. MAC's runs collapsed "
        f"(exact J below 1% of J*) in {s['collapsed']['mac']} of {s['runs']}, vanilla's in "
        f"{s['collapsed']['vanilla']} of {s['runs']}."
    )


PAPER_BUDGET = "the paper's budget"


def budget_label(p: dict) -> str:
    """ "the paper's budget" or "5× it": which of part A's budgets a pair is at."""
    paper = study.PAPER_GRIDS[p["map"]][2]
    return PAPER_BUDGET if p["budget"] == paper else f"{p['budget'] / paper:g}× it"


def budget_labels(ps: list[dict]) -> list[str]:
    """The `budget_label`s of the pairs, the paper's budget first."""
    return sorted({budget_label(p) for p in ps}, key=lambda b: b != PAPER_BUDGET)


def budgets(ps: list[dict]) -> str:
    """ "the paper's budget and 5× it" (or one of them): the budgets the pairs hold."""
    return " and ".join(budget_labels(ps))


def coverage(ps: list[dict]) -> str:
    """ "paper-6x6 9 of 9, paper-10x10 1 of 9": how many of each grid's part A settings the pairs hold, at each
    budget when they hold more than one ("paper-6x6 9 of 9 at the paper's budget, 3 of 9 at 5× it")."""
    per_grid = len(PROTOCOL_ORDER) * len(FORMULATION_ORDER)
    grids = sorted({p["map"] for p in ps}, key=lambda g: (g != "paper-6x6", g))
    labels = budget_labels(ps)
    if len(labels) == 1:
        return ", ".join(f"{g} {sum(p['map'] == g for p in ps)} of {per_grid}" for g in grids)
    per = lambda g, b: sum(p["map"] == g and budget_label(p) == b for p in ps)  # noqa: E731
    return ", ".join(f"{g} " + ", ".join(f"{per(g, b)} of {per_grid} at {b}" for b in labels) for g in grids)


def collapses_by_protocol(ps: list[dict], m: str) -> str:
    """ "paper 14 of 15, authors-code 9 of 15, …": method `m`'s collapsed runs out of its runs, per protocol."""
    parts = []
    for protocol in PROTOCOL_ORDER:
        mine = [p for p in ps if p["protocol"] == protocol]
        if mine:
            parts.append(f"{protocol} {sum(p[f'{m}_collapsed'] for p in mine)} of {sum(p['seeds'] for p in mine)}")
    return ", ".join(parts)


@functools.cache
def _floor(grid: str) -> float:
    """The least J/J* any policy earns on `grid` (the floor of its intervals)."""
    from mac_core.experiments.sweep import config_map
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import exact

    least, best = exact.gain_range(TabularMDP.from_grid(config_map(grid)))
    return least / best


def _cell(p: dict, m: str) -> str:
    """ "0.644 (0.198 to 1.000), 1 collapsed": the mean J/J* over seeds, its 95% interval clipped to the values
    J/J* can take, and the collapsed runs."""
    i = Interval(p[f"{m}_final"], p[f"{m}_final_ci"], p["seeds"], _floor(p["map"]), 1.0)
    collapsed = f", {p[f'{m}_collapsed']} collapsed" if p[f"{m}_collapsed"] else ""
    low, high = (round(x, 3) + 0.0 for x in (i.low, i.high))  # + 0.0: no "-0.000" from a floor of -1e-17
    return f"{i.mean:.3f} ({low:.3f} to {high:.3f}){collapsed}"


def table_rows(ps: list[dict]) -> list[dict]:
    """The pairs as the Findings page's table: one row per setting, the networks' finals and both verdicts."""
    return [
        {
            "grid": p["map"],
            "protocol": p["protocol"],
            "formulation": p["formulation"],
            "budget": f"{p['budget']:,}",
            "MAC (networks) J/J*": _cell(p, "mac"),
            "vanilla (networks) J/J*": _cell(p, "vanilla"),
            "networks' verdict": p["network_verdict"],
            "tabular verdict": p["tabular_verdict"],
        }
        for p in ps
    ]


def markdown_section(ps: list[dict]) -> str:
    """REPRODUCTION.md's section on the networks: what was run, the verdict, the table."""
    if not ps:
        return ""
    head = (
        "| grid | protocol | formulation | budget | MAC (networks) | vanilla (networks) | networks' verdict "
        "| tabular verdict |"
    )
    lines = [head, "|" + "---|" * 8]
    for p in ps:
        lines.append(
            f"| {p['map']} | {p['protocol']} | {p['formulation']} | {p['budget']:,} | {_cell(p, 'mac')} "
            f"| {_cell(p, 'vanilla')} "
            f"| {p['network_verdict']} | {p['tabular_verdict']} |"
        )
    lrs = study.FAIR_LRS_A_NETWORKS
    return "\n".join(
        [
            '## The authors\' networks (part A again, `features="mlp"`)',
            "",
            "The actor and the critic are the authors' two-layer ReLU networks (64, 64) on (row, col, goal row, goal "
            "col), for both methods; J(θ), ∇J and τ_mix are those of the policy the actor network induces, the critic "
            f"error is against the critic network's values. Part A ran again with them at {budgets(ps)}"
            + (
                ""
                if budget_labels(ps) != [PAPER_BUDGET]
                else f" (part N's runs at {study.LONG_BUDGET}× it are not in this table yet)"
            )
            + ", on the same seeds; the `fair` protocol's step "
            f"sizes were tuned over {', '.join(f'{x:g}' for x in lrs)}, a decade below the tabular grid "
            f"({', '.join(f'{x:g}' for x in study.FAIR_LRS_A)}): with SGD at 0.002 and at 0.01, MAC's networks "
            "ended at J = 0 on both tuning seeds of paper-6x6 (continue, 1M samples).",
            "",
            verdict_sentence(ps),
            "",
            f"MAC's collapsed runs by protocol: {collapses_by_protocol(ps, 'mac')}; vanilla's: "
            f"{collapses_by_protocol(ps, 'vanilla')}. A likely reason, not tested here: MAC's update weights the "
            "level-j correction by 2^j, and a network shares its weights between states, so one large step moves "
            "every state's policy at once, where a tabular learner's moves only the states its rollout visited.",
            "",
            "\n".join(lines),
            "",
        ]
    )
