"""Projector mode: one toggle in the sidebar (key `projector`, kept in the URL as ?projector=1) that makes the
type 1.5× larger (charts' 1.6×), lines thicker, the contrast high and every chart use the Okabe–Ito palette, on every page.

`app.py` draws the toggle and the page style (`sidebar`, every run, before the page); pages pass each figure
through `styled` before `st.plotly_chart` (or `ui.live_chart.chart`, the Train page's live charts).
"""

from __future__ import annotations

import streamlit as st

from mac_core.presentation.figures import projector_figure
from mac_core.serving.links import PROJECTOR_KEY

KEY = "projector"
_KEPT = "projector_kept"
"""The mode also kept outside the widget: a page switched to with st.switch_page starts without widget states."""

CSS_SCALE = 1.5
"""The page's type, widgets and gaps: 1.5× (the charts' type: mac_core.presentation.figures.PROJECTOR_SCALE)."""
_CSS = f"""<style>
/* Streamlit sizes its type in rem: a larger root font scales every text, widget and gap with it */
html {{ font-size: {16 * CSS_SCALE:.0f}px !important; }}
.stApp, .stApp p, .stApp li, .stApp label, .stApp span, .stApp h1, .stApp h2, .stApp h3,
[data-testid="stCaptionContainer"], [data-testid="stCaptionContainer"] *, [data-testid="stMetricLabel"],
[data-testid="stMetricValue"], [data-testid="stSidebar"] a span {{ color: #000000 !important; }}
.stApp {{ background: #FFFFFF !important; }}
[data-testid="stSidebar"] {{ background: #FFFFFF !important; border-right: 2px solid #000000; }}
/* a projector's screen is small: use its width for content, not for margins */
[data-testid="stMainBlockContainer"] {{ padding-left: 1.5rem !important; padding-right: 1.5rem !important;
  padding-top: 3rem !important; max-width: none !important; }}
[data-testid="stCaptionContainer"] {{ opacity: 1 !important; }}
[data-testid="stMetricValue"] > div {{ font-size: 1.75rem !important; }}  /* long numbers fit their column */
.stApp button {{ border-width: 2px !important; border-color: #000000; }}
.stApp button[kind="primary"], .stApp button[kind="primary"] * {{ color: #FFFFFF !important; }}
[data-testid="stMain"] a {{ color: #0047AB !important; text-decoration: underline; }}
</style>"""


def on() -> bool:
    return bool(st.session_state.get(KEY, False))


def _keep_in_url() -> None:
    if on():
        st.query_params[PROJECTOR_KEY] = "1"
    elif PROJECTOR_KEY in st.query_params:
        del st.query_params[PROJECTOR_KEY]


def sidebar() -> None:
    """The toggle (its first value from the URL), the page style when on, and the URL kept in step."""
    ss = st.session_state
    if KEY not in ss:  # first run, or st.switch_page dropped the widget's state: the kept value, else the URL
        ss[KEY] = ss.get(_KEPT, st.query_params.get(PROJECTOR_KEY, "") in ("1", "true", "on"))
    st.sidebar.toggle(
        "Projector mode",
        key=KEY,
        help="For a lecture hall: type 1.5× larger (charts' 1.6×), thicker lines, black on white, and every chart in the "
        "colour-blind-safe Okabe–Ito palette. Kept in the link (?projector=1).",
    )
    ss[_KEPT] = on()
    if on():
        st.html(_CSS)
    _keep_in_url()


def keep_in_url() -> None:
    """Put the mode back in the URL after a page that rewrote the query parameters."""
    _keep_in_url()


def styled(fig):
    """`fig` restyled for the projector when the mode is on (else `fig` itself)."""
    return projector_figure(fig) if on() else fig
