"""What the last Step did, in the lines and symbols of Algorithm 1: the Train page's `step_trace` box.

The numbers come from `mac_core.learning.trace` (the readable learner replaying the Step from the state and
stream it started from); this module only lays them out. It is shown while the runs are where that Step left
them, and goes once they move on (Train, Reset).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

from mac_core.learning.config import METHOD_LABELS
from mac_core.learning.estimators import j_max
from mac_core.learning.trace import IterationTrace, StepRecord, record_step
from mac_core.learning.trainer import Trainer
from mac_core.presentation import grid_figures as gridviz
from mac_core.truth import exact

from . import live_chart as LC
from . import projector as P
from . import widgets as W

KEY = "step_traces"
"""Where the session keeps (id of the trainer, the traces of its last Step)."""
ARROWS = ("stay", "↑", "↓", "←", "→")
REPLAYED_FEATURES = ("tabular", "coords")
"""The feature kinds the replay is tested on (tests/test_trace.py)."""
REPLAY_ALL_UP_TO = 2_000
"""A Step of at most this many samples over all runs is replayed whole at once (well under a second)."""


def step(tr: Trainer) -> None:
    """One iteration of every run of `tr`, remembering where each started and ended (for `show`)."""
    st.session_state[KEY] = (id(tr), record_step(tr))


def current(tr: Trainer | None) -> StepRecord | None:
    """The last Step if the runs are still where it left them, else None."""
    kept = st.session_state.get(KEY)
    if tr is None or kept is None or kept[0] != id(tr):
        return None
    runs = {(r.method, r.seed): r.state for r in tr.runs}
    for key, (_, _, after) in kept[1].runs.items():
        s = runs.get(key)
        if s is None or (s.t, s.samples) != (after.t, after.samples):
            return None
    return kept[1]


def _v(x: float) -> str:
    """A number as the box prints it: 4 significant digits, an exact 0 as 0."""
    return "0" if x == 0 else f"{x:.4g}"


def _p(x: float) -> str:
    """`_v`, in parentheses when negative (a product or difference then reads as one)."""
    return f"({_v(x)})" if x < 0 else _v(x)


def _cell(tr: Trainer, s: int) -> str:
    mdp = tr.mdp
    if mdp.coords is None:
        return f"state {s}"
    r, c = mdp.coords[s]
    kind = str(mdp.kinds[s]) if mdp.kinds is not None else ""
    return f"({r}, {c})" + (f" {kind}" if kind in ("S", "G", "H", "~") else "")


def _level_lines(x: IterationTrace) -> list[str]:
    cfg = x.cfg
    if x.level is None:
        return [f"**Line 3 — no level.** Vanilla AC rolls out a fixed $N = {x.n_drawn}$ samples and averages them."]
    j, p = x.level, x.level_probability
    if cfg.mlmc_variant == "paper":
        law = f"$P(j = {j}) = 2^{{-{j}}} = {_v(p)}$"
    else:
        law = (
            f"$P(j = {j}) = 2^{{-{j}}} / (1 - 2^{{-{j_max(cfg.t_max)}}}) = {_v(p)}$ (levels with "
            "$2^j > T_{\\max}$ are redrawn, as the authors' code does)"
        )
    if x.correction_dropped:
        size = f"$2^{{j_t}} = {1 << j} > T_{{\\max}} = {cfg.t_max}$: the correction is dropped, one sample, $l = l^0$"
    else:
        size = f"a rollout of $2^{{j_t}} = {x.n_drawn}$ samples ($T_{{\\max}} = {cfg.t_max}$)"
    return [f"**Line 3 — level.** $j_t \\sim \\mathrm{{Geom}}(1/2)$ drew $j_t = {j}$, with {law}: {size}."]


def _start_line(tr: Trainer, x: IterationTrace) -> str:
    where = _cell(tr, int(x.states[0]))
    if x.cfg.rollout_start == "restart":
        why = "the start: every rollout starts there (restart)"
    elif x.fresh_start:
        why = "a new episode, drawn from the start (the last one timed out)"
    else:
        why = "where the last rollout ended (the chain continues)"
    return f"**Line 4 — start.** $s^1_t$ = {where}, {why}."


def _rollout_table(tr: Trainer, x: IterationTrace) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "i": np.arange(1, x.n + 1),
            "sⁱ": [_cell(tr, int(s)) for s in x.states[:-1]],
            "aⁱ": [ARROWS[int(a)] if a < len(ARROWS) else str(a) for a in x.actions],
            "rⁱ": [_v(r) for r in x.rewards],
            "sⁱ⁺¹": [_cell(tr, int(s)) for s in x.states[1:]],
            "δᵢ": [_v(d) for d in x.delta],
            "wᵢ": [_v(w) for w in x.weights],
        }
    )


def _estimate_lines(x: IterationTrace) -> list[str]:
    terms = (
        "With $\\delta_i = r_i - \\eta_t + \\phi(s_{i+1})^\\top\\omega_t - \\phi(s_i)^\\top\\omega_t$: "
        "$f_i = r_i - \\eta_t$, $g_i = \\delta_i\\,\\phi(s_i)$, "
        "$h_i = \\delta_i\\,\\nabla_\\theta \\log \\pi_{\\theta_t}(a_i|s_i)$"
    )
    means = x.level_means(x.f_terms)
    if x.level is None:
        how = f", each averaged, $l = \\frac{{1}}{{N}}\\sum_i l_i$: $f = {_v(x.f)}$."
    elif means is not None:
        j = x.level
        f0, f1, f2 = means
        how = (
            f", combined as $l = l^0 + 2^{{j}}(l^{{j}} - l^{{j-1}}) = \\sum_i w_i l_i$ ($l^k$: the mean of the "
            f"first $2^k$ terms): $f = f^0 + 2^{{{j}}}(f^{{{j}}} - f^{{{j - 1}}}) = {_v(f0)} + {1 << j}"
            f"\\,({_v(f2)} - {_p(f1)}) = {_v(x.f)}$."
        )
    elif x.correction_dropped:
        how = f": one sample, $l = l^0$, so $f = f_1 = {_v(x.f)}$."
    else:
        how = (
            f": the episode ended after ${x.n}$ of $2^{{j_t}} = {x.n_drawn}$ samples, so the MLMC estimate "
            f"combines the ${x.n}$ it has with the weights $w_i$: $f = \\sum_i w_i f_i = {_v(x.f)}$."
        )
    norms = f"$\\|g\\| = {_v(float(np.linalg.norm(x.g)))}$, $\\|h\\| = {_v(float(np.linalg.norm(x.h)))}$" + (
        " ($w_1 = 0$: the first sample's $l^0$ cancels its share of $2^j(l^j - l^{j-1})$)" if means else ""
    )
    return [f"**Line 9 — estimates $f, g, h$.** {terms}{how} {norms}."]


def _update_lines(x: IterationTrace) -> list[str]:
    adagrad = x.cfg.adagrad
    step_w = "\\beta_t\\, g / (\\sqrt{\\textstyle\\sum g^2} + \\epsilon)" if adagrad else "\\beta_t\\, g"
    step_t = "\\alpha_t\\, h / (\\sqrt{\\textstyle\\sum h^2} + \\epsilon)" if adagrad else "\\alpha_t\\, h"
    lines = [
        "**Line 10 — updates** (signs as corrected in docs/design.md §4.5: $\\eta$ and $\\omega$ move *along* "
        "$f$ and $g$, the actor steps with $\\alpha_t$):",
        f"- $\\eta_{{t+1}} = \\eta_t + \\gamma_t f = {_v(x.eta)} + {_v(x.gamma)} \\times {_p(x.f)} = {_v(x.eta_next)}$",
        f"- $\\omega_{{t+1}} = \\Pi_{{\\|\\omega\\| \\le R_\\omega}}(\\omega_t + {step_w})$ with $\\beta_t = {_v(x.beta)}$"
        + (" (the projection changed ω)" if x.projected else ""),
        f"- $\\theta_{{t+1}} = \\theta_t + {step_t}$ with $\\alpha_t = {_v(x.alpha)}$",
    ]
    if x.rejected:
        lines.append(
            f"This update would have made {' and '.join(x.rejected)} diverge: the step was not taken and the run stopped."
        )
    return lines


def _visited_table(tr: Trainer, x: IterationTrace) -> pd.DataFrame:
    """ω (tabular) or V_ω = φᵀω (other features) and θ at the states the rollout acted in."""
    cols: dict = {"s": [_cell(tr, int(s)) for s in x.visited]}
    if x.one_hot:
        cols["ωₜ(s)"] = [_v(x.omega[s]) for s in x.visited]
        cols["g(s)"] = [_v(x.g[s]) for s in x.visited]
        cols["ωₜ₊₁(s)"] = [_v(x.omega_next[s]) for s in x.visited]
    else:
        phi = tr.phi
        cols["φ(s)ᵀωₜ"] = [_v(float(phi[s] @ x.omega)) for s in x.visited]
        cols["φ(s)ᵀωₜ₊₁"] = [_v(float(phi[s] @ x.omega_next)) for s in x.visited]
    if x.theta.ndim == 2 and x.theta.shape[0] == tr.mdp.n_states:
        d = x.theta_next - x.theta
        for a in range(min(d.shape[1], len(ARROWS))):
            cols[f"Δθ(s,{ARROWS[a]})"] = [_v(d[s, a]) for s in x.visited]
    return pd.DataFrame(cols)


def _omega_table(x: IterationTrace) -> pd.DataFrame:
    """ω component by component (features other than one-hot: a few weights shared by every state)."""
    if x.cfg.features != "coords":  # many weights: their norms
        norm = lambda v: _v(float(np.linalg.norm(v)))  # noqa: E731
        return pd.DataFrame({"‖ωₜ‖": [norm(x.omega)], "‖g‖": [norm(x.g)], "‖ωₜ₊₁‖": [norm(x.omega_next)]})
    names = ("row", "column", "bias")
    return pd.DataFrame(
        {
            "component": list(names),
            "ωₜ": [_v(v) for v in x.omega],
            "g": [_v(v) for v in x.g],
            "ωₜ₊₁": [_v(v) for v in x.omega_next],
        }
    )


def _summary(traces: tuple[IterationTrace, ...]) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "method": [METHOD_LABELS.get(x.method, x.method) for x in traces],
            "seed": [x.seed for x in traces],
            "jₜ": ["—" if x.level is None else str(x.level) for x in traces],
            "P(j = jₜ)": ["—" if x.level_probability is None else _v(x.level_probability) for x in traces],
            "samples": [x.n for x in traces],
            "f": [_v(x.f) for x in traces],
            "‖g‖": [_v(float(np.linalg.norm(x.g))) for x in traces],
            "‖h‖": [_v(float(np.linalg.norm(x.h))) for x in traces],
            "ηₜ₊₁": [_v(x.eta_next) for x in traces],
        }
    )


def _one(tr: Trainer, x: IterationTrace) -> None:
    for line in _level_lines(x):
        W.md(line)
    W.md(_start_line(tr, x))
    W.md(
        "**Lines 5–7 — rollout.** $a^i_t \\sim \\pi_{\\theta_t}(\\cdot|s^i_t)$, "
        "$s^{i+1}_t \\sim P(\\cdot|s^i_t, a^i_t)$, $r^i_t = r(s^i_t, a^i_t)$ for "
        f"$i = 1, \\dots, {x.n}$" + (f" (the episode ended at $i = {x.n}$)" if x.cut else "") + ":"
    )
    st.dataframe(_rollout_table(tr, x), hide_index=True)
    if tr.mdp.coords is not None:
        fig = gridviz.policy_figure(
            tr.mdp,
            exact.softmax(x.theta),
            title=f"{METHOD_LABELS.get(x.method, x.method)}, seed {x.seed}: π_θt and this rollout's cells",
            path=[int(s) for s in x.states],
            path_name="this rollout s¹ … sⁿ⁺¹",
            height=380,
        )
        LC.chart(P.styled(fig), key=f"step_grid_{x.method}")
    for line in _estimate_lines(x):
        W.md(line)
    W.md("\n".join(_update_lines(x)))
    if not (x.delta.any() or x.f_terms.any()):
        W.caption(
            "Every δᵢ and fᵢ is 0 here: each reward equals η_t and V_ω(sᵢ₊₁) = V_ω(sᵢ) along the rollout, so f, g "
            "and h are 0 and η, ω and θ do not move. So it goes early in a run (no reward yet, η = 0, ω = 0): "
            "Train a little, Pause, then Step to watch them learn."
        )
    what = "ω(s)" if x.one_hot else "V_ω(s) = φ(s)ᵀω"
    W.caption(
        f"At the states the rollout acted in: {what} before and after, and Δθ(s,·) = θₜ₊₁(s,·) − θₜ(s,·)"
        + (" (= αₜ h(s,·))" if not x.cfg.adagrad else "")
        + "; every other state is unchanged."
    )
    st.dataframe(_visited_table(tr, x), hide_index=True)
    if not x.one_hot:
        W.caption(f"{x.cfg.features} features: ω is shared by every state, component by component:")
        st.dataframe(_omega_table(x), hide_index=True)


def show(tr: Trainer | None) -> None:
    """The box of the last Step (nothing once the runs have moved on). The seed explained is replayed at once;
    the others too when the Step was short (`REPLAY_ALL_UP_TO`), else when picked."""
    record = current(tr)
    if record is None or not record.keys:
        return
    with st.container(key="step_trace"):
        seeds = sorted({seed for _, seed in record.keys})
        seed = st.session_state.get("step_seed")
        seed = seed if seed in seeds else seeds[0]
        try:
            shown = [record.trace(m, s) for m, s in record.keys if s == seed]
        except Exception:  # a feature kind the replay does not know: say so, never a traceback
            if tr.config.features in REPLAYED_FEATURES:
                raise
            st.info(
                f"The line-by-line view of a Step covers {' and '.join(REPLAYED_FEATURES)} features; with "
                f"{tr.config.features} features it is not shown (the Step itself ran)."
            )
            return
        title = (
            f"What this Step did: iteration t = {shown[0].t} of Algorithm 1, line by line (the paper's line numbers)"
        )
        with st.expander(title, expanded=True):
            st.selectbox(
                "Seed explained",
                seeds,
                index=seeds.index(seed),
                key="step_seed",
                help="Which seed's iteration to show line by line; the table at the bottom has every seed replayed.",
            )
            tabs = st.tabs([f"{METHOD_LABELS.get(x.method, x.method)}, seed {x.seed}" for x in shown])
            for tab, x in zip(tabs, shown, strict=True):
                with tab:
                    _one(tr, x)
            keys = record.keys if record.samples <= REPLAY_ALL_UP_TO else record.replayed
            traces = [record.trace(*k) for k in keys]
            if all(x.matches for x in traces):
                W.caption(
                    "Replayed by the readable learner (learners.py) from the state and random stream the Step started "
                    "from: it ends where the Trainer's compiled Step ended, θ, ω and η equal bit for bit."
                )
            else:
                st.warning("The readable learner's replay did not end where the Step did: these numbers may be off.")
            W.md("**Every run's iteration**" if len(keys) == len(record.keys) else "**The runs replayed so far**")
            st.dataframe(_summary(traces), hide_index=True)
            if len(keys) < len(record.keys):
                W.caption(
                    f"This Step took {record.samples:,} samples over {len(record.keys)} runs; the readable learner "
                    "replays a seed's runs when you pick it."
                )
