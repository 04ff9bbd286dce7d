"""Lessons: numbered steps, each set up with one click on the page it is about (content: mac_core/lessons.py)."""

import streamlit as st

from mac_core.presentation.lessons import LESSONS
from ui import lessons as ul
from ui import widgets as W

ss = st.session_state
st.title("Lessons")
W.caption(
    "Each step sets up one experiment with one click and says what to watch. Every sentence about a result is "
    "checked by a test that runs the same experiment with the same seeds."
)

i, k = ul.position()
ss["lesson_select"] = i  # the selector shows where this session is (Next lesson and Home move it too)
st.selectbox(
    "Lesson",
    range(len(LESSONS)),
    format_func=lambda j: LESSONS[j].title,
    key="lesson_select",
    on_change=lambda: ul.go_to(ss["lesson_select"], 0),
    help="Pick a lesson; it starts at step 1.",
)
lesson = LESSONS[i]
step = lesson.steps[k]
W.md(lesson.goal)
W.md(
    "\n".join(
        f"{n + 1}. " + (f"**{s.title}** ← you are here" if n == k else s.title) for n, s in enumerate(lesson.steps)
    )
)

with st.container(border=True, key="lesson_step"):
    W.subheader(f"Step {k + 1} of {len(lesson.steps)}: {step.title}")
    W.md(step.setup)
    if st.button(
        f"Set it up: open {ul.PAGE_NAMES[step.page]}",
        key="lesson_run",
        type="primary",
        icon=":material/play_arrow:",
        on_click=ul.prepare,
        args=(step,),
        help="Sets the grid and the page's controls for this step, then opens the page.",
    ):
        ul.open_page(step)
    W.md(f"**What to watch.** {step.watch}")

c1, c2, _ = st.columns([1, 1, 4])
if c1.button("Previous", key="lesson_prev", disabled=k == 0, icon=":material/chevron_left:", width="stretch"):
    ul.go_to(i, k - 1)
    st.rerun()
if c2.button(
    "Next",
    key="lesson_next",
    disabled=k + 1 == len(lesson.steps),
    icon=":material/chevron_right:",
    width="stretch",
    help="The next step (its setup is one click away).",
):
    ul.go_to(i, k + 1)
    st.rerun()
if k + 1 == len(lesson.steps) and i + 1 < len(LESSONS):
    if st.button(
        f"Next lesson: {LESSONS[i + 1].title}",
        key="lesson_next_lesson",
        icon=":material/school:",
        help="The next lesson, from its first step.",
    ):
        ul.go_to(i + 1, 0)
        st.rerun()
