"""Paper & theory (placeholder until its page lands)."""

import streamlit as st

st.title("Paper & theory")
st.info("This page is being built.")
