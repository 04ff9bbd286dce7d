"""The why under the verdict: each case is a small real experiment whose records lead to its sentence.

Every test trains the config headless (fixed seeds), reads the verdict as the Train page does, and asks that
the sentence names what the data show: where rollouts start, the goal's distance against vanilla's N and
MAC's longest rollout, τ_mix, step sizes that differ, a collapse, one seed, samples still too few, a grid
with nothing to learn or a trivially easy one.
"""

import numpy as np
import pytest

from mac_core.experiments import verdict
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.presentation import why
from mac_core.truth import exact

BASE = TrainConfig(
    map="paper-6x6",
    method="both",
    t_max=16,
    lr_actor=0.05,
    lr_critic=0.05,
    lr_reward=0.05,
    budget=1_000_000,
    rollout_start="restart",
    seeds=(0, 1, 2),
    record_points=100,
)
SLIP_1 = GridSpec(rows=PRESETS["paper-6x6"].rows, slip=1.0)
NEXT_TO_S = GridSpec.from_text("SG..\n....\n....")


def _mdp(spec) -> TabularMDP:
    return TabularMDP.from_grid(spec)


def run(samples: int | None = None, **changes):
    """(the trainer after `samples` (default: its budget), the verdict, the why) of BASE with `changes`."""
    cfg = BASE.replace(**changes)
    tr = Trainer(cfg)
    tr.advance(cfg.budget if samples is None else samples)
    table = tr.table()
    v = verdict.verdict(table, tr.j_star, {(r.method, r.seed) for r in tr.runs if r.stop_reason})
    return tr, v, why.why(cfg, tr.mdp, v, table, tr.j_star)


def _last_taus(tr) -> float:
    t = tr.table()
    last = []
    for r in tr.runs:
        sel = (t["method"] == r.method) & (t["seed"] == r.seed)
        taus = t["tau_mix"][sel]
        last.append(taus[np.isfinite(taus)][-1])
    return float(np.mean(last))


def test_restart_mac_reaches_the_goal_vanilla_does_not():
    tr, v, s = run()
    assert v.outcome == "mac"
    assert (tr.spec.shortest_path(), tr.config.learner("vanilla").rollout) == (10, 4)
    assert s.startswith(
        "Every rollout starts at S, 10 steps from the goal: vanilla's 4-sample rollouts never get there"
    )
    assert "one MAC rollout in 16 is 16 samples long (4.06 on average) and reaches it" in s
    assert f"τ_mix ≈ {_last_taus(tr):.0f} steps" in s
    assert s.count(".") == 2 and s.endswith(".")  # one sentence (the only other full stop is in 4.06)


def test_restart_with_the_goal_beyond_mac_s_longest_rollout():
    tr, v, s = run(map="paper-10x10", budget=200_000)
    mac, van = (v.estimates[m].mean for m in ("mac", "vanilla"))
    assert v.outcome == "none" and mac == van  # neither moved: both are the uniform policy
    assert "18 steps from the goal: farther than vanilla's N = 4 and than MAC's longest rollout (16 samples" in s
    assert "neither method ever sees a reward" in s and "a T_max of 32 or more" in s
    assert "too few samples" not in s  # more samples cannot help here


def test_restart_with_the_goal_within_vanilla_s_reach():
    tr, v, s = run(map=GridSpec.from_text("S..G\n....\n...."), budget=200_000)
    assert tr.spec.shortest_path() == 3 < tr.config.learner("vanilla").rollout
    assert "within reach of vanilla's 4-sample rollouts and of MAC's: both see rewards" in s


def test_continue_both_see_the_rewards_and_tie():
    tr, v, s = run(rollout_start="continue")
    assert v.outcome == "none"
    assert s.startswith("Each rollout starts where the last one ended (the paper's formulation)")
    assert "both see the rewards, so neither gains from seeing farther" in s
    assert "their intervals overlap at the end" in s
    assert f"τ_mix ≈ {_last_taus(tr):.0f} steps" in s


def test_episodes_vanilla_ahead_names_mac_s_noise():
    tr, v, s = run(rollout_start="continue", episode_length=200)
    assert v.outcome == "vanilla"
    assert s.startswith("Rollouts follow one another in episodes of 200 samples from S, 10 steps from the goal")
    assert "make its updates noisier than vanilla's" in s


def test_step_sizes_that_differ_are_named():
    tr, v, s = run(rollout_start="continue", lr_vanilla=0.01, budget=300_000)
    assert tr.config.learner("vanilla").step_sizes == (0.01,) * 3
    assert "the step sizes differ (MAC 0.05, 0.05, 0.05, vanilla 0.01, 0.01, 0.01)" in s


def test_adagrad_for_mac_only_is_named():
    tr, v, s = run(rollout_start="continue", optimizer="adagrad-mac", budget=300_000)
    assert "MAC scales its steps by AdaGrad and vanilla takes plain SGD steps" in s


def test_a_collapse_is_the_reason():
    tr, v, s = run(rollout_start="continue", lr_actor=50.0, lr_critic=1.0, lr_reward=1.0, budget=200_000)
    collapsed = sorted(r.seed for r in tr.runs if r.method == "mac" and r.records.collapsed_at)
    assert collapsed == [0, 1, 2] and not any(r.records.collapsed_at for r in tr.runs if r.method == "vanilla")
    assert s.startswith("MAC collapsed on seeds 0, 1, 2 (step size 50): its exact J fell below 1% of J*")


def test_one_seed_has_no_interval():
    tr, v, s = run(seeds=(0,), budget=300_000)
    assert "with one seed there is no interval, so the verdict cannot call either method ahead" in s


def test_too_few_samples_yet():
    tr, v, s = run(samples=200_000)
    assert v.outcome == "none" and v.samples == 200_000
    assert "at 200,000 of 1,000,000 samples both are still near the uniform policy's J: too few samples yet" in s


def test_slip_1_has_nothing_to_learn():
    low, high = exact.gain_range(_mdp(SLIP_1))
    assert high - low < 1e-12
    tr, v, s = run(map=SLIP_1, budget=50_000)
    assert s.startswith("Nothing to learn on this grid: every policy earns the same average reward")
    assert "(slip 1 replaces every action by a uniformly random one: the policy's choice changes nothing)" in s
    if v.outcome != "none":  # an "ahead" on equal J is rounding, and the sentence says so
        assert abs(v.estimates["mac"].mean - v.estimates["vanilla"].mean) < 1e-12
        assert f"the verdict's “{v.sentence}” rests on a gap of rounding size" in s
    assert why.grid_note(SLIP_1, why.gains(tr.mdp)).startswith("Nothing to learn")


def test_no_reward_anywhere_has_nothing_to_learn():
    spec = GridSpec(rows=PRESETS["paper-6x6"].rows, goal_reward=0.0)
    tr, v, s = run(map=spec, budget=20_000)
    assert "Nothing to learn" in s and "no cell pays a reward" in s


def test_a_goal_next_to_s_is_trivially_easy_not_degenerate():
    g = why.gains(_mdp(NEXT_TO_S))
    assert g[1] - g[0] > 0.5  # policies differ a lot: something to learn, but easily
    tr, v, s = run(map=NEXT_TO_S, budget=100_000)
    assert min(e.mean for e in v.estimates.values()) > 0.95
    assert s.startswith("The goal is one step from S") and "trivially easy" in s and "Nothing to learn" not in s
    assert why.grid_note(NEXT_TO_S, g).startswith("The goal is one step from S")
    assert why.grid_note(PRESETS["paper-6x6"], why.gains(_mdp(PRESETS["paper-6x6"]))) == ""


def test_one_method_has_nothing_to_compare():
    tr, v, s = run(method="mac", budget=50_000)
    assert v.outcome == "single" and s.startswith("Only MAC is training")


def test_no_records_no_sentence():
    cfg = BASE
    assert why.why(cfg, _mdp(cfg.grid_spec()), None, {}, 1.0) == ""


@pytest.mark.parametrize("tau", [3.0, 300.0])
def test_the_mixing_clause_quotes_tau_against_n_and_t_max(tau):
    clause = why._mixing(BASE, tau)
    assert (
        clause == f"the chain mixes in τ_mix ≈ {tau:.0f} steps under the current policies (vanilla's N = 4, T_max 16)"
    )


def test_long_vanilla_rollouts_cost_it_updates():
    """Lesson 3's longer vanilla rollouts: both reach the goal, and MAC makes about 8× as many updates."""
    from mac_core.presentation import lessons

    cfg = dict(lessons.CLAIM_CONFIGS)["long-vanilla-10"]
    tr = Trainer(cfg)
    tr.advance(cfg.budget)
    table = tr.table()
    v = verdict.verdict(table, tr.j_star)
    s = why.why(cfg, tr.mdp, v, table, tr.j_star)
    updates = {m: np.mean([r.state.t for r in tr.runs if r.method == m]) for m in ("mac", "vanilla")}
    assert v.outcome == "mac" and round(updates["mac"] / updates["vanilla"]) == 8
    assert "within reach of vanilla's 64-sample rollouts and of MAC's" in s
    assert "each of vanilla's updates costs 64 samples against MAC's 8.00 on average" in s and "about 8× as many" in s


def test_with_traps_the_goal_s_reward_is_the_one_vanilla_misses():
    """frozenlake-4x4's holes, made to cost 0.01: vanilla's short rollouts from S meet them (and learn from their
    penalty), so the sentence says it never sees the goal's reward, not that it never moves."""
    spec = GridSpec(rows=PRESETS["frozenlake-4x4"].rows, trap_reward=-0.01)
    tr, v, s = run(map=spec, budget=100_000)
    van = tr.table()["J"][tr.table()["method"] == "vanilla"]
    assert spec.shortest_path() == 6 > tr.config.learner("vanilla").rollout and np.ptp(van) > 0  # vanilla moves
    assert "vanilla's 4-sample rollouts never get there, so it never sees the goal's reward, while" in s
    assert "stays at the uniform policy" not in s
