"""Home: what MAC Lab is, where to start (the lessons), and where each page is."""

import streamlit as st

from ui import lessons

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

st.subheader("Start here")
st.markdown(
    "The **Lessons** page walks through the ideas step by step: each step sets up one experiment with one click "
    "and says what to watch. Lesson 1 is about mixing: what τ_mix measures, why bottlenecks and sticky cells mix "
    "slowly, and what sharpening a policy does to it."
)
if st.button(
    "Start lesson 1: mixing",
    key="home_lesson1",
    icon=":material/school:",
    type="primary",
    on_click=lessons.go_to,
    args=(0, 0),
    help="Opens the Lessons page at lesson 1, step 1.",
):
    st.switch_page(lessons.LESSONS_PAGE)

st.subheader("Pages")
c1, c2, c3 = st.columns(3)
with c1:
    st.page_link("app_pages/lessons.py", label="Lessons", icon=":material/school:")
    st.caption("Guided steps, one click each; every claim checked against the data.")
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
