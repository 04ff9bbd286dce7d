"""Page-wide CSS that every page gets (drawn by app.py before the page)."""

from __future__ import annotations

import streamlit as st

LIVE_CHARTS = """<style>
/* A plotly chart whose figure changed is a new element to Streamlit 1.68 (its id hashes the figure), so every
   live redraw mounts a fresh chart, and Streamlit keeps a fresh chart `visibility: hidden` until it has measured
   its container. On a busy browser that measuring lags the redraws: the main chart and the grids would be blank in
   many polls, or for good. Shown at once, plotly sizes the plot to its container by itself. */
.stPlotlyChart .js-plotly-plot { visibility: visible !important; }
</style>"""


def page_style() -> None:
    st.html(LIVE_CHARTS)
