"""MLMC estimator lab: take the multi-level Monte Carlo gradient estimator apart under a fixed policy."""

import numpy as np
import streamlit as st

from mac_core.experiments import mixing
from mac_core.experiments import mlmc_lab as lab
from mac_core.learning import estimators
from mac_core.presentation import figures
from ui import projector as P
from ui import state
from ui import training as tu
from ui import widgets as W

st.title("MLMC estimator lab")
W.md(
    r"""
Fix a policy π_θ. Each **estimate** rolls out a fresh trajectory and combines its per-sample policy-gradient terms
$h_i = \delta_i \nabla\log\pi_\theta(a_i|s_i)$ (with the *exact* critic, so only the estimator is on trial).
Write $l^j$ for the average of the first $2^j$ terms ($l^0 = h_0$, the first term alone).
**MLMC** draws a level $j \sim \mathrm{Geom}(1/2)$ (the paper's $J_t$; $P(j) = 2^{-j}$ for $j = 1, 2, \dots$) and
returns $l^0 + 2^j(l^j - l^{j-1})$ from a rollout of $2^j$ samples; the **fixed-N average** (vanilla AC) is the
average of N samples; the **average of T_max samples** is $l^{j_{\max}}$ with $j_{\max} = \lfloor\log_2 T_{\max}\rfloor$,
what MLMC aims at. Each is compared with the exact ∇J(θ): bias, variance and cost (samples per estimate), against T_max.
"""
)
spec = state.current_grid()
mdp = W.mdp_from_json(spec.to_json())

c1, c2, c3 = st.columns(3)
with c1:
    kind = st.radio(
        "Policy",
        ["uniform", "sharpened", "trained"],
        key="lab_policy",
        format_func={
            "uniform": "uniform",
            "sharpened": "sharpened toward the goal (β)",
            "trained": "trained (Train page)",
        }.get,
        help="Which fixed policy the estimators are tested on.",
    )
    beta = st.slider(
        "β (sharpness)",
        *mixing.BETA_RANGE,
        3.0,
        0.5,
        key="lab_beta",
        disabled=kind != "sharpened",
        help="Logit β on the actions along a shortest path to the goal (0: uniform). On an open grid τ_mix first falls, then climbs as β grows (see the Mixing explorer).",
    )
with c2:
    start_kind = st.radio(
        "Rollouts start from",
        ["stationary", "start"],
        key="lab_start",
        format_func={"stationary": "the stationary law d_θ", "start": "the start cell S"}.get,
        help="From d_θ every estimator of J is unbiased; from S a short rollout has not mixed yet and is biased.",
    )
    t_top = st.select_slider(
        "Largest T_max",
        [2**k for k in range(1, 9)],
        value=64,
        key="lab_tmax",
        help="T_max runs over the powers of two from 2 to this.",
    )
with c3:
    n = st.select_slider(
        "Estimates per point",
        [250, 500, 1000, 2000, 5000, 10000],
        value=1000,
        key="lab_n",
        help="More estimates: less sampling noise, longer wait.",
    )
    seed = W.number_box(
        "Seed", "lab_seed", 0, lab.MAX_SEED, step=1, default=0, help="Same seed, same estimates.", uses="the lab uses"
    )

theta = np.zeros((mdp.n_states, mdp.n_actions))
policy_note = "uniform policy"
if kind == "sharpened":
    theta = mixing.sharpened_logits(mdp, beta)
    policy_note = f"sharpened policy, β = {beta:g}"
elif kind == "trained":
    tr = tu.trainer()
    if tr is None or tr.spec != spec:
        st.warning("No training on this grid yet: train on the Train & compare page first. Using the uniform policy.")
    else:
        options = [f"{r.method} / seed {r.seed}" for r in tr.runs]
        pick = st.selectbox("Trained run", options, key="lab_run", help="Whose current policy to freeze.")
        run = tr.runs[options.index(pick)]
        theta = tr.policy_logits(run.state.theta).copy()
        policy_note = f"{figures.LABELS[run.method]} seed {run.seed} after {run.state.samples:,} samples"
start = "stationary" if start_kind == "stationary" else mdp.start_state
t_maxes = lab.t_max_range(t_top)
inputs = (spec.to_json(), theta.tobytes(), start, tuple(t_maxes), n, seed)

if st.button(
    "Run the comparison",
    key="lab_run_button",
    type="primary",
    help="Draws the estimates; takes a few seconds on big grids.",
):
    with st.spinner("Drawing estimates…"):
        st.session_state["lab_result"] = (inputs, policy_note, *lab.comparison(mdp, theta, t_top, n, seed, start=start))
result = st.session_state.get("lab_result")
if result is None:
    st.info("Choose a policy and press **Run the comparison**.")
    st.stop()
done_inputs, note, sweep, exact_means = result
if done_inputs != inputs:
    W.caption("The charts show the last comparison; press the button again for the current settings.")
W.subheader(f"Results for the {note}")
far = exact_means[max(exact_means)]
if done_inputs[2] != "stationary" and far["level"] < 0.5 * far["J"]:
    st.info(
        f"From S even the average of {max(exact_means)} samples expects a reward of {far['level']:.2g} per step, "
        f"{far['level'] / far['J']:.0%} of J = {far['J']:.2g}: most rollouts this long never reach the goal, so "
        "every estimator sees little of the reward. Sharpen the policy (β) or raise the largest T_max to see the "
        "bias fall with T_max."
    )

g1, g2 = st.columns(2)
g1.plotly_chart(
    P.styled(figures.lab_figure(sweep, "grad_bias", "Bias ‖E ĝ − ∇J‖ (dotted: noise floor)", "bias", noise=True)),
    width="stretch",
    key="lab_bias",
)
g2.plotly_chart(
    P.styled(figures.lab_figure(sweep, "grad_variance", "Variance E‖ĝ − E ĝ‖²", "variance")),
    width="stretch",
    key="lab_var",
)
g3, g4 = st.columns(2)
g3.plotly_chart(
    P.styled(figures.lab_figure(sweep, "cost", "Cost: samples per estimate", "mean rollout length", log_y=False)),
    width="stretch",
    key="lab_cost",
)
with g4:
    t_show = st.select_slider(
        "T_max for the level law",
        t_maxes,
        value=t_maxes[-1],
        key="lab_t_show",
        help="Shows the law of the level j (and so of the rollout length N) at this T_max.",
    )
    variant = st.radio(
        "Variant",
        ["paper", "reference-code"],
        horizontal=True,
        key="lab_variant",
        help="Which MLMC level rule to draw.",
    )
    levels = estimators.sample_levels(np.random.default_rng(seed).random(n), variant, t_show)
    st.plotly_chart(
        P.styled(figures.level_figure(t_show, estimators.level_probabilities(variant, t_show), levels, variant)),
        width="stretch",
        key="lab_levels",
    )

W.subheader("Proposition 3.1, seen exactly")
W.md(
    r"""
**In words:** with levels drawn as in the paper ($j \sim \mathrm{Geom}(1/2)$, the correction dropped when $2^j > T_{\max}$), the MLMC
estimate costs only about log₂T_max samples on average, yet its *expectation equals that of the plain average of
T_max samples* — the telescoping sum of the corrections cancels exactly. Its bias is therefore the bias of a
T_max-sample average, which shrinks like τ_mix / T_max (the paper's Õ(τ_mix log T_max / T_max) term). The authors' code redraws j until
$2^j \le T_{\max}$: the corrections are then over-weighted by $1/(1 - 2^{-j_{\max}})$ and the expectation moves away.
"""
)
rows = []
for t in sorted(exact_means):
    m = exact_means[t]
    stats = {s.estimator: s for name in sweep for s in sweep[name] if s.t_max == t}
    rows.append(
        {
            "T_max": t,
            "J (exact)": f"{m['J']:.6f}",
            "E[average of T_max] (exact)": f"{m['level']:.6f}",
            "E[MLMC paper] (exact)": f"{m['paper']:.6f}",
            "E[MLMC reference code] (exact)": f"{m['reference-code']:.6f}",
            "E[fixed N] (exact)": f"{m['fixed']:.6f}",
            "paper: sampled mean ± 2 s.e.": f"{stats['paper'].reward_mean:.5f} ± {2 * stats['paper'].reward_se:.5f}",
            "reference code: sampled mean ± 2 s.e.": f"{stats['reference-code'].reward_mean:.5f} ± {2 * stats['reference-code'].reward_se:.5f}",
        }
    )
st.dataframe(rows, hide_index=True, width="stretch")
W.caption(
    "Reward estimators of J(θ), computed exactly from P_θ^t (no sampling), beside the sampled means. "
    "'paper' equals 'average of T_max' to rounding; 'reference code' does not, unless the rollout starts at stationarity "
    "(then every average is unbiased and so is every combination)."
)
