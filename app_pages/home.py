"""Home: what MAC Lab is, where to start (the lessons), and where each page is."""

import streamlit as st

from mac_core.presentation import showcase
from ui import lessons
from ui import training as tu
from ui import widgets as W

st.title("MAC Lab")
W.md(
    """
An interactive lab for **average-reward actor-critic** and the **Multi-level Monte Carlo Actor-Critic (MAC)**
algorithm of Suttle, Bedi, Patel, Sadler, Koppel and Manocha (ICML 2023).

Build a grid world, train MAC and a vanilla actor-critic side by side on the same sample budget, and compare
what the learners estimate with the *exact* average reward J(θ), the optimum J*, the policy-gradient norm,
the critic's error and the mixing time of the chain the policy induces.
"""
)

W.subheader("See it in one click")
W.md(
    "Two experiments from lesson 3, side by side, the same but for where a rollout starts: each button opens "
    f"**Train & compare** and starts training at once ({showcase.WIN.config.budget:,} samples per run, "
    f"{len(showcase.WIN.config.seeds)} seeds); under the verdict the page says why the methods compare as they do."
)
for col, show in zip(st.columns(2, border=True), showcase.SHOWCASES, strict=True):
    with col:
        W.md(f"**{show.title}**")
        W.md(show.text())
        if st.button(
            show.button,
            key=f"home_{show.key}",
            type="primary" if show is showcase.WIN else "secondary",
            icon=":material/play_arrow:",
            help=f"Opens Train & compare with this experiment ({len(show.config.seeds)} seeds, both methods) and "
            "starts training.",
        ):
            tu.open_in_train(show.config, train=True)
st.page_link(
    "app_pages/findings.py",
    label="Findings: every setting the study tried, and which method is ahead there",
    icon=":material/fact_check:",
)

W.subheader("Start here")
W.md(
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

W.subheader("Pages")
c1, c2, c3 = st.columns(3)
with c1:
    st.page_link("app_pages/lessons.py", label="Lessons", icon=":material/school:")
    W.caption("Guided steps, one click each; every claim checked against the data.")
    st.page_link("app_pages/grid_builder.py", label="Grid builder", icon=":material/grid_on:")
    W.caption("Presets, painting, text maps, upload/download; exact J*, τ_mix.")
with c2:
    st.page_link("app_pages/train.py", label="Train & compare", icon=":material/monitoring:")
    W.caption("MAC vs vanilla AC, several seeds, exact diagnostics.")
    st.page_link("app_pages/mlmc.py", label="MLMC estimator lab", icon=":material/casino:")
    W.caption("Rollout levels, bias and variance of the estimator.")
    st.page_link("app_pages/findings.py", label="Findings", icon=":material/fact_check:")
    W.caption("The reproduction study's verdicts, each one click from Train & compare.")
with c3:
    st.page_link("app_pages/mixing.py", label="Mixing explorer", icon=":material/cyclone:")
    W.caption("τ_mix as the policy sharpens; why fixed rollouts fail.")
    st.page_link("app_pages/theory.py", label="Paper & theory", icon=":material/menu_book:")
    W.caption("Algorithm 1, Prop. 3.1, the paper's tables.")
