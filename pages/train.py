"""Train & compare (placeholder until its page lands)."""

import streamlit as st

st.title("Train & compare")
st.info("This page is being built.")
