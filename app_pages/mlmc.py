"""MLMC estimator lab: take the multi-level Monte Carlo gradient estimator apart under a fixed policy."""

import numpy as np
import streamlit as st

from mac_core import estimators, figures, lab, mixing
from ui import state
from ui import training as tu
from ui import widgets as W

st.title("MLMC estimator lab")
st.markdown(
    """
Fix a policy π_θ. Each **estimate** rolls out a fresh trajectory and combines its per-sample policy-gradient terms
h_i = δ_i ∇log π_θ(a_i|s_i) (with the *exact* critic, so only the estimator is on trial):
**MLMC** draws a level J ~ Geom(1/2) and uses l⁰ + 2ᴶ(lᴶ − lᴶ⁻¹) with 2ᴶ samples; the **fixed-N average**
(vanilla AC) uses N samples; the **average of T_max samples** is l^{j_max}, what MLMC aims at.
Each is compared with the exact ∇J(θ): bias, variance and cost (samples per estimate), against T_max.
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
    beta = st.slider("β (sharpness)", 0.0, 8.0, 3.0, 0.5, key="lab_beta", disabled=kind != "sharpened",
                     help="Logit β on the actions along a shortest path to the goal; larger β mixes more slowly.")  # fmt: skip
with c2:
    start_kind = st.radio(
        "Rollouts start from",
        ["stationary", "start"],
        key="lab_start",
        format_func={"stationary": "the stationary law d_θ", "start": "the start cell S"}.get,
        help="From d_θ every estimator of J is unbiased; from S a short rollout has not mixed yet and is biased.",
    )
    t_top = st.select_slider("Largest T_max", [2**k for k in range(1, 9)], value=64, key="lab_tmax",
                             help="T_max runs over the powers of two from 2 to this.")  # fmt: skip
with c3:
    n = st.select_slider("Estimates per point", [250, 500, 1000, 2000, 5000, 10000], value=1000, key="lab_n",
                         help="More estimates: less sampling noise, longer wait.")  # fmt: skip
    seed = st.number_input("Seed", 0, 2**31 - 1, 0, key="lab_seed", help="Same seed, same estimates.")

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
        theta = run.state.theta.copy()
        policy_note = f"{figures.LABELS[run.method]} seed {run.seed} after {run.state.samples:,} samples"
start = "stationary" if start_kind == "stationary" else mdp.start_state
t_maxes = [2**k for k in range(1, int(np.log2(t_top)) + 1)]
inputs = (spec.to_json(), theta.tobytes(), start, tuple(t_maxes), n, seed)

if st.button("Run the comparison", key="lab_run_button", type="primary",
             help="Draws the estimates; takes a few seconds on big grids."):  # fmt: skip
    with st.spinner("Drawing estimates…"):
        st.session_state["lab_result"] = (
            inputs,
            policy_note,
            lab.sweep(mdp, theta, ["paper", "reference-code", "fixed", "level"], t_maxes, n, seed, start=start),
            {t: lab.exact_reward_means(mdp, theta, t, start) for t in t_maxes},
        )
result = st.session_state.get("lab_result")
if result is None:
    st.info("Choose a policy and press **Run the comparison**.")
    st.stop()
done_inputs, note, sweep, exact_means = result
if done_inputs != inputs:
    st.caption("The charts show the last comparison; press the button again for the current settings.")
st.subheader(f"Results for the {note}")

g1, g2 = st.columns(2)
g1.plotly_chart(figures.lab_figure(sweep, "grad_bias", "Bias ‖E ĝ − ∇J‖ (dotted: noise floor)", "bias", noise=True),
                width="stretch", key="lab_bias")  # fmt: skip
g2.plotly_chart(figures.lab_figure(sweep, "grad_variance", "Variance E‖ĝ − E ĝ‖²", "variance"),
                width="stretch", key="lab_var")  # fmt: skip
g3, g4 = st.columns(2)
g3.plotly_chart(figures.lab_figure(sweep, "cost", "Cost: samples per estimate", "mean rollout length", log_y=False),
                width="stretch", key="lab_cost")  # fmt: skip
with g4:
    t_show = st.select_slider("T_max for the level law", t_maxes, value=t_maxes[-1], key="lab_t_show",
                              help="Shows the law of J and N at this T_max.")  # fmt: skip
    variant = st.radio("Variant", ["paper", "reference-code"], horizontal=True, key="lab_variant",
                       help="Which MLMC level rule to draw.")  # fmt: skip
    levels = estimators.sample_levels(np.random.default_rng(seed).random(n), variant, t_show)
    st.plotly_chart(figures.level_figure(t_show, estimators.level_probabilities(variant, t_show), levels, variant),
                    width="stretch", key="lab_levels")  # fmt: skip

st.subheader("Proposition 3.1, seen exactly")
st.markdown(
    """
**In words:** with levels drawn as in the paper (J ~ Geom(1/2), the correction dropped when 2ᴶ > T_max), the MLMC
estimate costs only about log₂T_max samples on average, yet its *expectation equals that of the plain average of
T_max samples* — the telescoping sum of the corrections cancels exactly. Its bias is therefore the bias of a
T_max-sample average, which shrinks like τ_mix / T_max (the paper's Õ(τ_mix log T_max / T_max) term). The authors' code redraws J until
2ᴶ ≤ T_max: the corrections are then over-weighted by 1/(1 − 2^{−j_max}) and the expectation moves away.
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
st.caption(
    "Reward estimators of J(θ), computed exactly from P_θ^t (no sampling), beside the sampled means. "
    "'paper' equals 'average of T_max' to rounding; 'reference code' does not, unless the rollout starts at stationarity "
    "(then every average is unbiased and so is every combination)."
)
