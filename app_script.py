"""MAC Lab's script, run for every page view (app.py serves it): the page config, the page list, the sidebars and
the lesson being followed."""

import streamlit as st

from ui import projector, state, style
from ui.lessons import sidebar as lesson_sidebar
from ui.widgets import glossary_sidebar

st.set_page_config(page_title="MAC Lab", page_icon="🧭", layout="wide")
state.warm_up_kernels()  # once per server: the compiled training code ready before the first Train

pages = [
    st.Page("app_pages/home.py", title="Home", icon=":material/home:", default=True),
    st.Page("app_pages/lessons.py", title="Lessons", icon=":material/school:"),
    st.Page("app_pages/grid_builder.py", title="Grid builder", icon=":material/grid_on:"),
    st.Page("app_pages/train.py", title="Train & compare", icon=":material/monitoring:"),
    st.Page("app_pages/mlmc.py", title="MLMC estimator lab", icon=":material/casino:"),
    st.Page("app_pages/mixing.py", title="Mixing explorer", icon=":material/cyclone:"),
    st.Page("app_pages/findings.py", title="Findings", icon=":material/fact_check:"),
    st.Page("app_pages/theory.py", title="Paper & theory", icon=":material/menu_book:"),
]
page = st.navigation(pages)
style.page_style()  # live charts are never left hidden (see ui/style.py)
projector.sidebar()  # projector mode: a toggle on every page, kept in the URL
lesson_sidebar(page.title)  # the step being followed, beside the page it is about
glossary_sidebar()  # every symbol and its meaning (the pages' tooltips define the ones they print)
page.run()
projector.keep_in_url()  # after a page that rewrote the query parameters
