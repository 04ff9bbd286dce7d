"""Grid builder (placeholder until its page lands)."""

import streamlit as st

st.title("Grid builder")
st.info("This page is being built.")
