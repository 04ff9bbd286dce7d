"""MAC Lab: entry point. Sets the page config and registers the pages; nothing else."""

import streamlit as st

st.set_page_config(page_title="MAC Lab", page_icon="🧭", layout="wide")

pages = [
    st.Page("pages/home.py", title="Home", icon="🏠", default=True),
    st.Page("pages/grid_builder.py", title="Grid builder", icon="🧱"),
    st.Page("pages/train.py", title="Train & compare", icon="📈"),
    st.Page("pages/mlmc.py", title="MLMC estimator lab", icon="🎲"),
    st.Page("pages/mixing.py", title="Mixing explorer", icon="🌀"),
    st.Page("pages/theory.py", title="Paper & theory", icon="📜"),
]
st.navigation(pages).run()
