"""Mixing explorer (placeholder until its page lands)."""

import streamlit as st

st.title("Mixing explorer")
st.info("This page is being built.")
