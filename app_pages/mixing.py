"""Mixing explorer: τ_mix(θ) as the policy sharpens and as slip changes; why a fixed rollout length fails."""

from __future__ import annotations

import numpy as np
import streamlit as st

from mac_core import PRESETS, GridSpec
from mac_core.experiments import mixing as mx
from mac_core.presentation import grid_figures as gv
from ui import projector as P
from ui import widgets as W
from ui.state import current_grid

ss = st.session_state
BIG = 400  # above this many states the sweeps wait for a toggle (each τ_mix can cost seconds there)
CURRENT = "current grid (from the builder)"


def _spec_named(choice: str) -> GridSpec:
    return current_grid() if choice == CURRENT else PRESETS[choice]


st.title("Mixing explorer")
W.md(
    "The mixing time τ_mix(θ) is how many steps the chain of policy π_θ needs before the state no longer "
    "remembers where it started (worst start, total-variation distance ≤ 1/4). It depends on the policy, so it "
    "changes during training; MAC assumes no bound on it in advance. Here the policy is "
    "π_β = softmax(β · 1[a = the move along a shortest path to the goal]): β = 0 is the uniform random walk, large "
    "β walks straight to the goal. On an open grid τ_mix first **falls** as β grows (a drift toward the goal "
    "forgets the start sooner), then **climbs** once the policy is nearly deterministic (its chain goes round one "
    "loop S → … → G → S and is nearly periodic)."
)

top = st.columns([2, 1, 1], vertical_alignment="bottom")
choice = top[0].selectbox("Grid", [CURRENT, *PRESETS], key="mix_grid")
beta = top[1].slider("Sharpness β", *mx.BETA_RANGE, 4.0, 0.5, key="beta", help="Logit of the shortest-path move.")
spec = _spec_named(choice)
spec_json = spec.to_json()
mdp = W.mdp_from_json(spec_json)
if int(mdp.reachable.sum()) > mx.TAU_MAX_STATES:
    st.warning(
        f"This grid has {int(mdp.reachable.sum()):,} reachable states. The explorer's exact mixing times take dense "
        f"matrix powers, over a minute each at this size, so it works on grids of up to {mx.TAU_MAX_STATES:,} "
        "states (30×30): pick a preset above, or a smaller grid on the Grid builder page."
    )
    st.stop()
big = int(mdp.reachable.sum()) > BIG
if big:
    heavy = top[2].toggle(
        "Compute sweeps", value=False, key=f"mix_heavy_{hash(spec_json)}", help="Large grid: sweeps take a while."
    )
else:
    heavy = True
    top[2].caption(f"{mdp.n_states} states, slip {spec.slip:g}")

facts = W.sharpened_facts(spec_json, beta)
facts0 = W.sharpened_facts(spec_json, 0.0)

# -- 1. the policy and its numbers --------------------------------------------------------------------------
left, right = st.columns([1, 1], gap="large")
with left:
    pi = mx.sharpened_policy(mdp, beta)
    st.plotly_chart(
        P.styled(
            gv.policy_figure(
                mdp, pi, title=f"π_β with β = {beta:g} on {spec.name or 'custom'}", path=mx.shortest_path_cells(spec)
            )
        ),
        key="mix_policy",
    )
with right:
    k = st.columns(3)
    W.metric(k[0], "τ_mix(π_β)", W.fmt_tau(facts.tau), help="Steps until max_s ‖Pᵗ(s,·) − d‖_TV ≤ 1/4.")
    W.metric(k[1], "J(π_β)", f"{facts.J:.4g}", help="Exact average reward of π_β.")
    W.metric(k[2], "τ_mix uniform (β=0)", W.fmt_tau(facts0.tau))
    betas = [0, 1, 2, 3, 4, 5, 6, 7, 8] if not big else [0, 2, 4, 6, 8]
    if heavy:
        with st.spinner("τ_mix for each β…"):
            sweep = [W.sharpened_facts(spec_json, float(b)) for b in betas]
        taus = [f.tau if f.tau is not None else np.nan for f in sweep]
        fig = gv.line_figure(
            [("τ_mix(π_β)", betas, taus)],
            title="Mixing time as the policy sharpens",
            xtitle="β (sharpness of the policy)",
            ytitle="τ_mix (steps, log scale)",
            log_y=True,
            markers=True,
            height=330,
        )
        fig.add_vline(x=beta, line=dict(color="#888", dash="dot"))
        st.plotly_chart(P.styled(fig), key="mix_tau_beta")
        figj = gv.line_figure(
            [("J(π_β)", betas, [f.J for f in sweep])],
            title="…while the average reward rises",
            xtitle="β (sharpness of the policy)",
            ytitle="J(π_β)",
            markers=True,
            height=300,
        )
        figj.add_vline(x=beta, line=dict(color="#888", dash="dot"))
        st.plotly_chart(P.styled(figj), key="mix_J_beta")
        if any(np.isnan(taus)):
            W.caption(f"Missing points: the chain had not mixed by t = {mx.TAU_CAP} (nearly periodic).")
    else:
        st.info("This grid is large: switch on **Compute sweeps** to draw τ_mix(β) and J(β).")

# -- 2. slip and TV curves -----------------------------------------------------------------------------------
W.subheader("Distance to stationarity for a few β")
a, b = st.columns(2, gap="large")
with a:
    if heavy:
        shown = sorted({0.0, 2.0, float(beta)})
        fs = {bb: W.sharpened_facts(spec_json, bb) for bb in shown}
        known = [f.tau for f in fs.values() if f.tau is not None]
        horizon = int(min(mx.TAU_CAP, 2.5 * max(known))) if known else 2000
        curves, taus = [], {}
        for bb in shown:
            t, tv = W.sharpened_tv(spec_json, bb, max(horizon, 20))
            label = f"β = {bb:g}"
            curves.append((label, t, tv))
            taus[label] = fs[bb].tau
        st.plotly_chart(
            P.styled(gv.tv_figure(curves, taus=taus, title="max_s ‖Pᵗ(s,·) − d‖_TV (diamonds: τ_mix)")), key="mix_tv"
        )
        W.caption(
            "A sharp policy's chain goes round the same loop S → … → G → S: the distance stays high for a long "
            "time (it is nearly periodic), so τ_mix explodes."
        )
with b:
    if heavy:
        slips = [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]
        with st.spinner("τ_mix for each slip…"):
            sf = [W.slip_facts(spec_json, p, beta) for p in slips]
        fig = gv.line_figure(
            [(f"τ_mix(π_β), β = {beta:g}", slips, [f.tau if f.tau is not None else np.nan for f in sf])],
            title="Mixing time against slip",
            xtitle="slip probability",
            ytitle="τ_mix (steps, log scale)",
            log_y=True,
            markers=True,
        )
        st.plotly_chart(P.styled(fig), key="mix_slip")
        W.caption(
            "Slip replaces the action by a random one: it breaks the loop of a sharp policy and so *speeds up* "
            "mixing; for the uniform walk (β = 0) it changes nothing, since a random action replaced by a random "
            "action is still random."
        )

# -- 3. fixed rollout lengths -----------------------------------------------------------------------------------
W.subheader("Why one fixed rollout length cannot fit every mixing time")
W.md(
    "Vanilla actor-critic averages a **fixed** number N of consecutive samples. Because consecutive states are "
    "correlated, that average is biased, and the bias shrinks only once N is large compared with the chain's "
    "memory. Below, computed exactly from Pᵗ (no sampling): the worst-case bias over start states of an N-step "
    "average of any signal with values in [0, 1],  b_N = max_s ‖(1/N) Σ_{t<N} Pᵗ(s,·) − d‖_TV, and the bias of the "
    "N-step mean reward started from S, |E[(r₁+…+r_N)/N] − J|."
)
cfg = st.columns(4)
opts = [CURRENT, *PRESETS]
ga = cfg[0].selectbox("Setup A: grid", opts, index=opts.index("paper-6x6"), key="bias_grid_a")
BETA_HELP = "Sharpness β of this setup's policy π_β (0: the uniform random walk)."
ba = W.number_box(
    "A: β", "bias_beta_a", *mx.BETA_RANGE, step=0.5, default=0.0, help=BETA_HELP, uses="A uses", where=cfg[1]
)
gb = cfg[2].selectbox("Setup B: grid", opts, index=opts.index("four-rooms"), key="bias_grid_b")
bb_ = W.number_box(
    "B: β", "bias_beta_b", *mx.BETA_RANGE, step=0.5, default=0.0, help=BETA_HELP, uses="B uses", where=cfg[3]
)
tol = st.select_slider("Tolerance on b_N", [0.01, 0.02, 0.05, 0.1, 0.2], value=0.05, key="bias_tol")

setups = []
for name, g, bt in (("A", ga, ba), ("B", gb, bb_)):
    sj = _spec_named(g).to_json()
    n_states = int(W.mdp_from_json(sj).reachable.sum())
    if n_states > BIG and not heavy:
        st.info(f"Setup {name} is a large grid: switch on **Compute sweeps** above.")
        continue
    f = W.sharpened_facts(sj, float(bt))
    occ, rew = W.sharpened_bias(sj, float(bt), 8192)
    label = f"{name}: {_spec_named(g).name or 'custom'}, β = {bt:g} (τ_mix {W.fmt_tau(f.tau)})"
    setups.append((name, label, f, occ, rew))

if setups:
    c1, c2 = st.columns(2, gap="large")
    with c1:
        fig = gv.line_figure(
            [(lab, occ[0], occ[1]) for _, lab, _, occ, _ in setups],
            title="Worst-case bias of an N-step average",
            xtitle="rollout length N (log scale)",
            ytitle="b_N (log scale)",
            log_x=True,
            log_y=True,
            markers=True,
        )
        fig.add_hline(y=tol, line=dict(color="#555", dash="dash"), annotation_text=f"tolerance {tol:g}")
        st.plotly_chart(P.styled(fig), key="bias_occ")
    with c2:
        fig = gv.line_figure(
            [(lab, rew[0][::7], np.maximum(rew[1][::7], 1e-12)) for _, lab, _, _, rew in setups],
            title="Bias of the N-step mean reward from S",
            xtitle="rollout length N (log scale)",
            ytitle="|E[mean of N rewards] − J| (log scale)",
            log_x=True,
            log_y=True,
        )
        st.plotly_chart(P.styled(fig), key="bias_rew")
    needed = {name: mx.rollout_length_for(occ[0], occ[1], tol) for name, _lab, _f, occ, _ in setups}
    lines = []
    for name, _lab, f, _occ, _ in setups:
        n = needed[name]
        lines.append(f"- **{name}** (τ_mix {W.fmt_tau(f.tau)}) needs N ≈ {n if n else '> 8192'} for b_N ≤ {tol:g}.")
    if len(setups) == 2 and all(needed.values()):
        (na, _, _, occ_a, _), (nb, _, _, occ_b, _) = setups
        short, long_ = sorted([na, nb], key=lambda x: needed[x])
        occ_long = occ_b if long_ == nb else occ_a
        i = int(np.searchsorted(occ_long[0], needed[short]))
        i = min(i, len(occ_long[1]) - 1)
        lines.append(
            f"- An N tuned for **{short}** (N = {needed[short]}) leaves **{long_}** with b_N ≈ "
            f"{occ_long[1][i]:.3f}, {occ_long[1][i] / tol:.1f}× the tolerance. MAC does not fix N: it draws "
            "N = 2ʲ with a level j ~ Geom(1/2), so long rollouts happen (rarely) whatever the mixing time is, and the "
            "MLMC weights 2ʲ make the average as if N were T_max (Prop. 3.1)."
        )
    W.md("\n".join(lines))
    W.caption(
        "Try A = B = paper-10x10 with β = 0 and β = 6: τ_mix grows 13×, yet the sharp policy needs *shorter* "
        "rollouts. Its chain is nearly periodic (it loops S → … → G → S): that keeps the distance of Pᵗ itself "
        "high for long (so τ_mix is large) but averages out within a rollout. τ_mix is a worst case and an upper "
        "bound on what the bias needs; slow mixing through bottlenecks (four-rooms, bottleneck, sticky cells) "
        "is what really demands long rollouts."
    )
