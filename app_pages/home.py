"""Home: what MAC Lab is, a 60-second first lesson, and where each page is."""

import streamlit as st

from ui.state import warm_up_kernels

warm_up_kernels()  # compiles the training code in the background while this page is read
st.title("MAC Lab")
st.markdown(
    """
An interactive lab for **average-reward actor-critic** and the **Multi-level Monte Carlo Actor-Critic (MAC)**
algorithm of Suttle, Bedi, Patel, Sadler, Koppel and Manocha (ICML 2023).

Build a grid world, train MAC and a vanilla actor-critic side by side on the same sample budget, and compare
what the learners estimate with the *exact* average reward J(θ), the optimum J*, the policy-gradient norm,
the critic's error and the mixing time of the chain the policy induces.
"""
)

st.subheader("Your first lesson (60 seconds)")
st.markdown(
    """
1. **Grid builder** — pick the preset *paper-10x10*. Read the live facts: the uniform random policy earns
   J ≈ 0.0013 per step while the best policy earns J* = 1/18, and its chain forgets its start after τ_mix = 64 steps.
   Paint a few walls with the brush and watch τ_mix change.
2. **Mixing explorer** — drag *β* from 0 to 6. The policy walks more and more straight to the goal, J rises,
   and τ_mix explodes (64 → 846): *the better the policy, the slower its chain mixes.* That is the problem MAC solves.
3. **Train & compare** — press Train. MAC draws rollouts of random length 2^J (J ~ Geom(1/2), capped by T_max);
   vanilla AC uses a fixed length. Both curves are plotted against samples processed, next to the exact J*.
4. **Paper & theory** — the algorithm with the paper's typos fixed, Proposition 3.1 in words, and one click to
   rerun each of the paper's two experiments.
"""
)

st.subheader("Pages")
c1, c2, c3 = st.columns(3)
with c1:
    st.page_link("app_pages/grid_builder.py", label="Grid builder", icon=":material/grid_on:")
    st.caption("Presets, painting, text maps, upload/download; exact J*, τ_mix.")
with c2:
    st.page_link("app_pages/train.py", label="Train & compare", icon=":material/monitoring:")
    st.caption("MAC vs vanilla AC, several seeds, exact diagnostics.")
    st.page_link("app_pages/mlmc.py", label="MLMC estimator lab", icon=":material/casino:")
    st.caption("Rollout levels, bias and variance of the estimator.")
with c3:
    st.page_link("app_pages/mixing.py", label="Mixing explorer", icon=":material/cyclone:")
    st.caption("τ_mix as the policy sharpens; why fixed rollouts fail.")
    st.page_link("app_pages/theory.py", label="Paper & theory", icon=":material/menu_book:")
    st.caption("Algorithm 1, Prop. 3.1, the paper's tables.")
