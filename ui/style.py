"""Page-wide CSS that every page gets (drawn by app_script.py before the page)."""

from __future__ import annotations

import streamlit as st

LIVE_CHARTS = """<style>
/* A plotly chart whose figure changed is a new element to Streamlit 1.68 (its id hashes the figure), so a redraw
   mounts a fresh chart, and Streamlit keeps a fresh chart `visibility: hidden` until it has measured its
   container; on a busy browser that measuring lags, and a chart stays blank. Shown at once, plotly sizes the plot
   to its container by itself. (The Train page's live charts are not st.plotly_chart: see ui/live_chart.py.) */
.stPlotlyChart .js-plotly-plot { visibility: visible !important; }
/* the Train page's holder of its status style (`quiet_status`) takes no room */
.st-key-quiet_status { display: none !important; }
</style>"""


QUIET_STATUS = """<style>
/* While the live charts redraw, a fragment reruns several times a second and Streamlit's status widget (the
   "Running…" mark and its Stop button, top right) would flash on and off with each rerun: on a projector that
   flicker distracts, its Stop stops a redraw, not the training, and each flash costs the browser a repaint.
   The progress readout says "running" instead. */
[data-testid="stStatusWidget"] { display: none !important; }
</style>"""


def page_style() -> None:
    st.html(LIVE_CHARTS)


def quiet_status(on: bool) -> None:
    """Hide Streamlit's status widget (`QUIET_STATUS`) while `on`. Drawn at every run, at the same place, as an element
    of the page (a style alone would go to Streamlit's event container, which only a rerun of the whole page
    clears): the next rerun of the fragment that drew it with `on` false takes the style away, and the elements
    after it keep their places (a live chart moved to another place would be mounted afresh)."""
    with st.container(key="quiet_status"):
        if on:
            st.html(QUIET_STATUS + "<span></span>")
