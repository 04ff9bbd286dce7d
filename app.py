"""MAC Lab: entry point. Sets the page config and registers the pages; nothing else."""

import streamlit as st

st.set_page_config(page_title="MAC Lab", page_icon="🧭", layout="wide")

pages = [
    st.Page("pages/home.py", title="Home", icon="🏠", default=True),
]
st.navigation(pages).run()
