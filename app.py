"""MAC Lab: entry point. Sets the page config and registers the pages; nothing else."""

import streamlit as st

st.set_page_config(page_title="MAC Lab", page_icon=":material/explore:", layout="wide")

pages = [
    st.Page("app_pages/home.py", title="Home", icon=":material/home:", default=True),
    st.Page("app_pages/grid_builder.py", title="Grid builder", icon=":material/grid_on:"),
    st.Page("app_pages/train.py", title="Train & compare", icon=":material/monitoring:"),
    st.Page("app_pages/mlmc.py", title="MLMC estimator lab", icon=":material/casino:"),
    st.Page("app_pages/mixing.py", title="Mixing explorer", icon=":material/cyclone:"),
    st.Page("app_pages/theory.py", title="Paper & theory", icon=":material/menu_book:"),
]
st.navigation(pages).run()
