"""MLMC estimator lab (placeholder until its page lands)."""

import streamlit as st

st.title("MLMC estimator lab")
st.info("This page is being built.")
