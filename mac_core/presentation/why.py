"""Why the methods compare as they do: one plain sentence from the config, the MDP and the run's data.

`why` reads where a rollout starts (continue, episodes, restart), the shortest distance from S to the goal
against vanilla's fixed N and MAC's rollouts (its longest, T_max, and its mean), the mixing time τ_mix the
records hold, step sizes that differ between the methods, a collapse, one seed, samples still too few, and
a grid with nothing to learn (`nothing_to_learn`: every policy earns the same J) or a trivially easy one
(`trivial_note`: the goal next to S). The Train page shows it under the verdict; the HTML report too.
"""

from __future__ import annotations

import math

import numpy as np

from mac_core.experiments.verdict import Verdict
from mac_core.learning import estimators
from mac_core.learning.config import METHOD_LABELS as LABELS
from mac_core.learning.config import TrainConfig
from mac_core.model.grid import GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

SAME_GAIN = 1e-9
"""Least and largest average reward closer than this (relative to their size, at least 1e-9): every policy
earns the same J, there is nothing to learn."""


def gains(mdp: TabularMDP) -> tuple[float, float] | None:
    """`exact.gain_range(mdp)`, or None when it cannot be certified (then no grid is called degenerate)."""
    try:
        return exact.gain_range(mdp)
    except exact.NotConverged:
        return None


def _same_gain(g: tuple[float, float] | None) -> bool:
    return g is not None and abs(g[1] - g[0]) <= SAME_GAIN * max(1.0, abs(g[0]), abs(g[1]))


def _reason(spec: GridSpec) -> str:
    """Why every policy of `spec` earns the same J, as far as the map says (else "")."""
    if spec.slip >= 1:
        return "slip 1 replaces every action by a uniformly random one: the policy's choice changes nothing"
    rewarding = [c for c, r in (("G", spec.goal_reward), ("H", spec.trap_reward)) if spec.find(c) and r != 0]
    if not rewarding:
        return "no cell pays a reward"
    if spec.shortest_path() is None and not spec.find("H"):
        return "the goal cannot be reached from S"
    return ""


def nothing_to_learn(spec: GridSpec, g: tuple[float, float] | None, short: bool = False) -> str:
    """A note that the grid is degenerate (every policy earns the same average reward `g`), with why; else "".
    `short`: without what it means for the verdict (the Train page's note beside the controls)."""
    if not _same_gain(g):
        return ""
    reason = _reason(spec)
    return (
        f"Nothing to learn on this grid: every policy earns the same average reward, J = {g[1]:.4g}"
        + (f" ({reason})" if reason else "")
        + ("" if short else "; J/J* = 1 from the first sample says nothing about either method")
    )


def trivial_note(spec: GridSpec) -> str:
    """A note that the goal is next to S (the task is trivially easy); else ""."""
    if spec.shortest_path() != 1:
        return ""
    return (
        "The goal is one step from S: the shortest rollout of either method reaches it, so the task is trivially "
        "easy and says little about MLMC"
    )


def grid_note(spec: GridSpec, g: tuple[float, float] | None) -> str:
    """The Train page's note on a degenerate or trivially easy grid, one sentence ending in a full stop; else ""."""
    note = nothing_to_learn(spec, g, short=True) or trivial_note(spec)
    return note + "." if note else ""


# -- what the records say ------------------------------------------------------------------------------------
def _runs(table: dict):
    for m in ("mac", "vanilla"):
        sel_m = table["method"] == m
        for s in np.unique(table["seed"][sel_m]):
            yield m, int(s), sel_m & (table["seed"] == s)


def _collapsed(table: dict) -> dict[str, list[int]]:
    """{method: seeds flagged collapsed}."""
    out: dict[str, list[int]] = {}
    if "collapsed" not in table:
        return out
    for m, s, sel in _runs(table):
        if np.any(table["collapsed"][sel] > 0):
            out.setdefault(m, []).append(s)
    return out


def _tau_now(table: dict) -> float | None:
    """The mean over runs of each run's last recorded τ_mix (None when none is recorded)."""
    if "tau_mix" not in table:
        return None
    last = []
    for _, _, sel in _runs(table):
        t = table["tau_mix"][sel]
        t = t[np.isfinite(t)]
        if len(t):
            last.append(float(t[-1]))
    return float(np.mean(last)) if last else None


def _uniform_ratio(table: dict, j_star: float) -> float | None:
    """J/J* of the first record (every run starts at the uniform policy), None when J* is not positive."""
    if not len(table["J"]) or not (math.isfinite(j_star) and j_star > 0):
        return None
    return float(table["J"][0]) / j_star


def _steps(n: int) -> str:
    return f"{n} step" + ("" if n == 1 else "s")


# -- the sentence ------------------------------------------------------------------------------------------
def _reach(config: TrainConfig, d: int | None, outcome: str) -> tuple[str, bool]:
    """(the clause on where rollouts start, whether each method's rollouts reach the goal and what follows from
    it for `outcome`; hopeless: neither can ever see a reward)."""
    n = config.learner("vanilla").rollout
    t_max = config.t_max
    longest = estimators.max_rollout(t_max)
    p_long = float(estimators.level_probabilities(config.mlmc_variant, t_max)[-1])
    mean = estimators.expected_rollout_length(config.mlmc_variant, t_max)
    spec = config.grid_spec()
    # with no trap a rollout that never reaches the goal sees no reward at all: its learner never moves
    trap = bool(spec.find("H")) and spec.trap_reward != 0
    reward = "the goal's reward" if trap else "a reward"
    mac_long = f"one MAC rollout in {round(1 / p_long)} is {longest} samples long ({mean:.2f} on average)"
    seeing = {
        "mac": f", and {mac_long} sees farther ahead"
        if n < 2 * mean
        else f", and each of vanilla's updates costs {n} samples against MAC's {mean:.2f} on average, so on the same "
        f"budget MAC makes about {n / mean:.0f}× as many",
        "vanilla": ", and MAC's rare long rollouts, weighted up by 2ʲ, make its updates noisier than vanilla's",
    }.get(outcome, ", so neither gains from seeing farther")
    if d is None:
        return "No path leads from S to the goal, so only a trap's reward, if any, can be learnt", False
    if config.rollout_start == "restart":
        where = f"Every rollout starts at S, {_steps(d)} from the goal"
        if d > longest:
            return (
                f"{where}: farther than vanilla's N = {n} and than MAC's longest rollout ({longest} samples at "
                f"T_max {t_max}), so neither method ever sees {reward}"
                + ("" if trap else " and both stay at the uniform policy")
                + "; a T_max "
                f"of {1 << max(1, math.ceil(math.log2(d)))} or more lets MAC's longest rollouts reach it",
                True,
            )
        if d > n:
            return (
                f"{where}: vanilla's {n}-sample rollouts never get there, so it never sees {reward}"
                + ("" if trap else " and stays at the uniform policy")
                + f", while {mac_long} and reaches it",
                False,
            )
        return f"{where}, within reach of vanilla's {n}-sample rollouts and of MAC's: both see rewards{seeing}", False
    if config.episode_length > 0:
        length = config.episode_length
        where = f"Rollouts follow one another in episodes of {length} samples from S, {_steps(d)} from the goal"
        if d > length:
            return f"{where}: farther than an episode reaches, so neither method ever sees {reward}", True
        return (
            f"{where}: within an episode vanilla's {n}-sample rollouts walk on and reach it as MAC's do{seeing}",
            False,
        )
    return (
        f"Each rollout starts where the last one ended (the paper's formulation), so over time vanilla's {n}-sample "
        f"rollouts walk the whole chain and pass the goal, {_steps(d)} from S, as MAC's do: both see the "
        f"rewards{seeing}",
        False,
    )


def _mixing(config: TrainConfig, tau: float | None) -> str:
    if tau is None:
        return ""
    n = config.learner("vanilla").rollout
    return f"the chain mixes in τ_mix ≈ {tau:.0f} steps under the current policies (vanilla's N = {n}, T_max {config.t_max})"


def _step_sizes(config: TrainConfig) -> str:
    mac, van = config.learner("mac"), config.learner("vanilla")
    if mac.adagrad != van.adagrad:
        which = ("MAC", "vanilla") if mac.adagrad else ("vanilla", "MAC")
        return (
            f"{which[0]} scales its steps by AdaGrad and {which[1]} takes plain SGD steps, so part of the gap is the "
            "optimiser, not the estimator"
        )
    if mac.step_sizes != van.step_sizes:
        fmt = lambda s: ", ".join(f"{x:g}" for x in s)  # noqa: E731
        return (
            f"the step sizes differ (MAC {fmt(mac.step_sizes)}, vanilla {fmt(van.step_sizes)}), so part of the "
            "gap is the step size, not the estimator"
        )
    return ""


def why(
    config: TrainConfig,
    mdp: TabularMDP,
    v: Verdict | None,
    table: dict,
    j_star: float,
    g: tuple[float, float] | None = None,
) -> str:
    """One plain sentence on why the methods compare as they do for this config and these records ("" before
    the first record). `g` is `gains(mdp)` (computed here when not given)."""
    if v is None:
        return ""
    spec = config.grid_spec()
    g = gains(mdp) if g is None else g
    note = nothing_to_learn(spec, g)
    if note:
        if v.outcome in ("mac", "vanilla"):
            note += f"; the verdict's “{v.sentence}” rests on a gap of rounding size, not on learning"
        return note + "."
    if v.outcome == "single":
        (only,) = v.estimates or {config.methods[0]: None}
        return f"Only {LABELS[only]} is training, so there is nothing to compare it with: set Method to both."
    collapsed = _collapsed(table)
    if collapsed:
        parts = [
            f"{LABELS[m]} collapsed on seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))} (step size "
            f"{config.learner(m).step_sizes[0]:g})"
            for m, seeds in collapsed.items()
        ]
        return (
            " and ".join(parts)
            + f": {'its' if len(parts) == 1 else 'their'} exact J fell below 1% of J*, and that, not the estimator, "
            "decides the comparison; a smaller step size usually avoids it."
        )
    trivial = trivial_note(spec)
    main, hopeless = (trivial, False) if trivial else _reach(config, spec.shortest_path(), v.outcome)
    clauses = [main]
    mixing = "" if hopeless or trivial else _mixing(config, _tau_now(table))
    if mixing:
        clauses.append(mixing)
    sizes = _step_sizes(config)
    if sizes:
        clauses.append(sizes)
    one_seed = any(not e.has_interval for e in v.estimates.values())
    if one_seed:
        clauses.append(
            "with one seed there is no interval, so the verdict cannot call either method ahead: train 3 or more"
        )
    elif v.outcome == "none" and not hopeless:
        if v.samples < config.budget:
            u = _uniform_ratio(table, j_star)
            near = (
                u is not None
                and all(abs(e.mean - u) < 0.05 * (1 - u) for e in v.estimates.values())
                and v.unit == "J/J*"
            )
            clauses.append(
                f"at {v.samples:,} of {config.budget:,} samples "
                + ("both are still near the uniform policy's J" if near else "their intervals still overlap")
                + ": too few samples yet, more may separate them"
            )
        else:
            clauses.append("their intervals overlap at the end, so any difference is smaller than the seeds' spread")
    return "; ".join(clauses) + "."
