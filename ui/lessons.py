"""Session side of the lessons: where the learner is, applying a step's setup, the guide in the sidebar."""

from __future__ import annotations

import streamlit as st

from mac_core.presentation.lessons import LESSONS, PAGES, Step

from .state import set_grid
from .widgets import md

PAGE_FILES = {
    "builder": "app_pages/grid_builder.py",
    "mixing": "app_pages/mixing.py",
    "mlmc": "app_pages/mlmc.py",
    "train": "app_pages/train.py",
}
PAGE_NAMES = {
    "builder": "the Grid builder",
    "mixing": "the Mixing explorer",
    "mlmc": "the MLMC estimator lab",
    "train": "Train & compare",
}
"""Each page as a sentence names it ("open the Grid builder", "open Train & compare")."""
LESSONS_PAGE = "app_pages/lessons.py"
BUILDER_KEYS = ("map_text", "preset", "n_rows", "n_cols", "slip", "goal_reward", "trap_reward", "stick")
"""The Grid builder's widgets that mirror the grid; dropped so the builder redraws them from the new grid."""


def position() -> tuple[int, int]:
    """(lesson index, step index) of this session, clipped to the lessons that exist."""
    i, k = st.session_state.get("lesson_at", (0, 0))
    i = min(max(i, 0), len(LESSONS) - 1)
    return i, min(max(k, 0), len(LESSONS[i].steps) - 1)


def go_to(i: int, k: int) -> None:
    st.session_state["lesson_at"] = (i, k)


def current_step() -> Step:
    i, k = position()
    return LESSONS[i].steps[k]


def prepare(step: Step) -> None:
    """Set up the step's experiment: the grid and the page's widget values (a button callback, so that the
    values count as set by a callback, the supported way to change a widget)."""
    ss = st.session_state
    set_grid(step.grid)
    for key in BUILDER_KEYS:
        ss.pop(key, None)
    for key, value in step.state.items():
        ss[key] = value
    if step.train is not None:
        ss["train_preset"] = step.train  # the Train page sets every control from it (and drops the old runs)
    ss["lesson_open"] = True


def open_page(step: Step) -> None:
    st.switch_page(PAGE_FILES[step.page])


def sidebar(page_title: str) -> None:
    """On the page of the step being followed, the step's 'what to watch' and a way on (call before the page runs)."""
    ss = st.session_state
    if not ss.get("lesson_open"):
        return
    i, k = position()
    step = LESSONS[i].steps[k]
    if PAGES[step.page] != page_title:
        return
    with st.sidebar.container(border=True, key="lesson_guide"):
        md(f"**Lesson {i + 1}, step {k + 1} of {len(LESSONS[i].steps)}: {step.title}**")
        c1, c2 = st.columns(2)
        if c1.button("Lesson", key="lesson_back", icon=":material/arrow_back:", help="Back to the lesson's text."):
            st.switch_page(LESSONS_PAGE)
        last = k + 1 == len(LESSONS[i].steps)
        if c2.button("Next step", key="lesson_bar_next", disabled=last, help="Read the next step of the lesson."):
            go_to(i, k + 1)
            st.switch_page(LESSONS_PAGE)
        md(f"**What to watch.** {step.watch}")
