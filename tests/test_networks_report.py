"""Part A with the authors' networks beside the tabular part A: the pairing, the counts the Findings page and
REPRODUCTION.md print, and one networks' finding trained again, giving its numbers."""

import os

import pytest

from mac_core.experiments import study
from mac_core.experiments.stats import t_interval
from mac_core.experiments.verdict import verdict
from mac_core.learning.trainer import Trainer
from mac_core.presentation import networks_report as nr


def _row(protocol, formulation, verdict, mac=(0.5, 0.1, 0), vanilla=(0.9, 0.05, 1), grid="paper-6x6", seeds=5):
    return {
        "part": "A",
        "map": grid,
        "protocol": protocol,
        "formulation": formulation,
        "budget": "3000000",
        "seeds": str(seeds),
        "verdict": verdict,
        **{f"mac_{k}": str(v) for k, v in zip(("final", "final_ci", "collapsed"), mac, strict=True)},
        **{f"vanilla_{k}": str(v) for k, v in zip(("final", "final_ci", "collapsed"), vanilla, strict=True)},
        "config": "{}",
    }


def test_pairs_count_verdicts_changes_and_collapses():
    tabular = [
        _row("paper", "continue", "no clear difference"),
        _row("fair", "restart", "MAC ahead"),
        _row("paper", "episodes", "vanilla ahead"),
        {**_row("paper", "continue", "MAC ahead"), "part": "B"},  # another part: never a twin
    ]
    networks = [
        _row("paper", "episodes", "vanilla ahead", mac=(0.0, 0.0, 5)),
        _row("paper", "continue", "vanilla ahead", mac=(0.0, 0.0, 4)),
        _row("fair", "restart", "no clear difference", vanilla=(0.1, 0.2, 0)),
        _row("authors-code", "continue", "MAC ahead"),  # no tabular twin: left out
    ]
    ps = nr.pairs(tabular, networks)
    assert [(p["protocol"], p["formulation"]) for p in ps] == [
        ("paper", "continue"),
        ("paper", "episodes"),
        ("fair", "restart"),
    ]
    s = nr.summary(ps)
    assert s["settings"] == 3 and s["runs"] == 15
    assert s["verdicts"] == {"MAC ahead": 0, "vanilla ahead": 2, "no clear difference": 1}
    assert [(p["protocol"], p["formulation"]) for p in s["changed"]] == [("paper", "continue"), ("fair", "restart")]
    assert s["collapsed"] == {"mac": 9, "vanilla": 2}
    text = nr.verdict_sentence(ps)
    assert "MAC is ahead in 0 of the 3 part A settings" in text and "vanilla AC is ahead in 2" in text
    assert nr.coverage(ps) == "paper-6x6 3 of 9"
    assert "differs from the tabular learners' in 2 settings of 3" in text
    assert "MAC's runs collapsed (exact J below 1% of J*) in 9 of 15, vanilla's in 2 of 15" in text
    assert nr.collapses_by_protocol(ps, "mac") == "paper 9 of 10, fair 0 of 5"
    assert nr.verdict_sentence([]).startswith("The networks' part A has not been run")


def test_pairs_at_both_budgets_say_so_and_count_each():
    """Part N at the paper's budget and 5× it: the text names both budgets and counts each grid's settings at each."""
    long = str(study.LONG_BUDGET * study.PAPER_GRIDS["paper-6x6"][2])
    tabular = [_row("paper", "continue", "x"), {**_row("paper", "continue", "x"), "budget": long}]
    networks = [_row("paper", "continue", "x"), {**_row("paper", "continue", "x"), "budget": long}]
    ps = nr.pairs(tabular, networks)
    assert [p["budget"] for p in ps] == [3_000_000, 15_000_000]
    assert nr.budgets(ps) == "the paper's budget and 5× it"
    assert nr.coverage(ps) == "paper-6x6 1 of 9 at the paper's budget, 1 of 9 at 5× it"
    assert "at the paper's budget and 5× it" in nr.verdict_sentence(ps)
    assert nr.budgets(ps[:1]) == "the paper's budget" and nr.coverage(ps[:1]) == "paper-6x6 1 of 9"
    assert [r["budget"] for r in nr.table_rows(ps)] == ["3,000,000", "15,000,000"]
    assert "| 15,000,000 |" in nr.markdown_section(ps) and "not in this table yet" not in nr.markdown_section(ps)
    assert "part N's runs at 5× it are not in this table yet" in nr.markdown_section(ps[:1])


def test_an_interval_is_clipped_to_what_j_can_be():
    (p,) = nr.pairs([_row("paper", "continue", "x")], [_row("paper", "continue", "x", mac=(0.9, 0.5, 0))])
    assert nr.table_rows([p])[0]["MAC (networks) J/J*"] == "0.900 (0.400 to 1.000)"
    (p,) = nr.pairs([_row("paper", "continue", "x")], [_row("paper", "continue", "x", mac=(0.1, 0.5, 2))])
    assert nr.table_rows([p])[0]["MAC (networks) J/J*"] == "0.100 (0.000 to 0.600), 2 collapsed"


NETWORKS = study.read_findings(study.NETWORK_FINDINGS_CSV)


def test_the_committed_networks_table_pairs_every_row_and_opens_with_the_networks():
    assert NETWORKS, "no networks' findings table in the package"
    ps = nr.pairs(study.read_findings(), NETWORKS)
    assert len(ps) == len(NETWORKS)  # every networks' finding has its tabular twin
    assert all(study.finding_config(f).features == "mlp" for f in NETWORKS)
    section = nr.markdown_section(ps)
    assert nr.verdict_sentence(ps) in section and section.count("\n| paper-") == len(ps)


@pytest.mark.slow
def test_a_networks_finding_whose_verdict_changed_trains_to_its_numbers():
    """The first networks' finding whose verdict differs from the tabular one, opened and trained headless:
    the same means, intervals, verdict and collapses (the sweep and the Trainer run the same compiled
    network learner on the same seeds)."""
    ps = nr.pairs(study.read_findings(), NETWORKS)
    changed = nr.summary(ps)["changed"]
    assert changed, "with the networks, no verdict changed"
    row = next(f for f in NETWORKS if nr.key(f) == nr.key(changed[0]))
    cfg = study.finding_config(row)
    tr = Trainer(cfg)
    while not tr.done:
        tr.advance(cfg.budget, workers=os.cpu_count() or 1)
    res = tr.results()
    assert verdict(tr.table(), tr.j_star, running=False).sentence == row["verdict"]
    for m in ("mac", "vanilla"):
        i = t_interval(res.final(m) / res.j_star)
        assert (round(i.mean, 4), round(i.half, 4)) == (float(row[f"{m}_final"]), float(row[f"{m}_final_ci"])), m
        assert sum(1 for key in res.collapsed if key.startswith(f"{m}/")) == int(row[f"{m}_collapsed"]), m


@pytest.mark.slow
@pytest.mark.parametrize("lr", [0.002, 0.01])
def test_macs_networks_collapse_at_the_steps_the_fair_grid_stays_below(lr):
    """What `study.FAIR_LRS_A_NETWORKS` and REPRODUCTION.md say: with SGD at 0.002 and at 0.01, MAC's networks
    end at J = 0 on both tuning seeds of paper-6x6 (continue, 1M samples)."""
    from mac_core.experiments.protocols import paper_config, protocol_config
    from mac_core.experiments.sweep import FORMULATIONS

    cfg = protocol_config(
        paper_config("fig1a", method="mac", features="mlp", seeds=study.TUNE_SEEDS, budget=1_000_000),
        "fair",
    ).replace(**FORMULATIONS["continue"], lr_actor=lr, lr_critic=lr, lr_reward=lr, record_points=100, tau_points=0)
    tr = Trainer(cfg)
    while not tr.done:
        tr.advance(cfg.budget, workers=os.cpu_count() or 1)
    res = tr.results()
    assert list(res.final("mac") / res.j_star) == pytest.approx([0.0, 0.0], abs=1e-3)
