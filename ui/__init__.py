"""Streamlit-side helpers shared by the pages (session state, widgets). The maths lives in mac_core."""
