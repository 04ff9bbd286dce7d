"""Projector mode: one toggle in the sidebar (key `projector`, kept in the URL as ?projector=1) that makes the
type 1.5× larger (charts' 1.6×), lines thicker, the contrast high and every chart use the Okabe–Ito palette, on every page.

`app_script.py` draws the toggle and the page style (`sidebar`, every run, before the page); pages pass each figure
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
GUIDE_SCALE = 1.25
"""The lesson guide's type in the sidebar: the longest "what to watch" (about 500 characters) fits beside the
main chart at 1280×720 at 1.25× the normal type."""
GUIDE_SIDEBAR_PX = 420
"""The sidebar's width while it holds a lesson's guide (else Streamlit's own)."""
_NAV = 1.0
"""The page links' type (the lecturer's to click, not the hall's to read): the normal size."""
_CSS = f"""<style>
/* Streamlit sizes its type in rem: a larger root font scales every text, widget and gap with it */
html {{ font-size: {16 * CSS_SCALE:.0f}px !important; }}
.stApp, .stApp p, .stApp li, .stApp label, .stApp span, .stApp h1, .stApp h2, .stApp h3,
[data-testid="stCaptionContainer"], [data-testid="stCaptionContainer"] *, [data-testid="stMetricLabel"],
[data-testid="stMetricValue"], [data-testid="stSidebar"] a span, .mac-lab-readout * {{ color: #000000 !important; }}
.stApp {{ background: #FFFFFF !important; }}
[data-testid="stSidebar"] {{ background: #FFFFFF !important; border-right: 2px solid #000000; }}
/* a projector's screen is small: use its width for content, not for margins */
[data-testid="stMainBlockContainer"] {{ padding-left: 1.5rem !important; padding-right: 1.5rem !important;
  padding-top: 2.75rem !important; max-width: none !important; }}
[data-testid="stHeader"] {{ height: 2.5rem !important; min-height: 0 !important; }}
[data-testid="stCaptionContainer"] {{ opacity: 1 !important; }}
[data-testid="stMetricValue"] > div, .mac-lab-metric-value {{ font-size: 1.75rem !important; }}  /* long numbers fit */
.stApp button, .stApp a[data-testid^="stBaseLinkButton"] {{ border-width: 2px !important; border-color: #000000; }}
.stApp button[kind="primary"], .stApp button[kind="primary"] * {{ color: #FFFFFF !important; }}
[data-testid="stMain"] a {{ color: #0047AB !important; text-decoration: underline; }}
/* a link drawn as a button (the downloads) reads as the buttons beside it */
[data-testid="stMain"] a[data-testid^="stBaseLinkButton"], [data-testid="stMain"] a[data-testid^="stBaseLinkButton"] * {{
  color: #000000 !important; text-decoration: none !important; }}
/* no label is cut off with an ellipsis: buttons, metric labels, download buttons and the page links wrap */
.stApp .stMarkdownEllipsis, .stApp .stMarkdownEllipsis *, [data-testid="stSidebarNav"] a span {{
  white-space: normal !important; text-overflow: clip !important; overflow: visible !important;
  word-break: normal !important; overflow-wrap: normal !important; }}
/* a label too narrow for a word overflows (a test sees it) rather than breaking the word ("Row/s") */
.stApp label, .stApp label * {{ word-break: normal !important; overflow-wrap: normal !important; }}
.stApp h1 {{ font-size: 1.75rem !important; padding-top: 0 !important; }}
/* the sidebar: the page links in the page's normal type (the lecturer's, not the hall's), less padding */
[data-testid="stSidebarHeader"] {{ height: 3rem !important; padding-top: 0.5rem !important; }}
[data-testid="stSidebarNav"] a span {{ font-size: {16 * _NAV:.0f}px !important; line-height: 1.25 !important; }}
[data-testid="stSidebarNav"] li a {{ min-height: 0 !important; padding-top: 2px !important; padding-bottom: 2px !important; }}
[data-testid="stSidebarUserContent"], [data-testid="stSidebarNav"] {{ padding-left: 0.5rem !important;
  padding-right: 0.5rem !important; }}
/* a lesson followed: its guide first in a wider sidebar, the page links under it, so that the guide's
   "what to watch" and the page's main chart are on one 1280×720 screen */
[data-testid="stSidebar"]:has(.st-key-lesson_guide) {{ width: {GUIDE_SIDEBAR_PX}px !important;
  min-width: {GUIDE_SIDEBAR_PX}px !important; max-width: {GUIDE_SIDEBAR_PX}px !important; }}
[data-testid="stSidebarContent"]:has(.st-key-lesson_guide) {{ display: flex; flex-direction: column;
  padding-left: 0.5rem !important; padding-right: 0.5rem !important; }}
[data-testid="stSidebarContent"]:has(.st-key-lesson_guide) [data-testid="stSidebarUserContent"] {{ order: 1; }}
[data-testid="stSidebarContent"]:has(.st-key-lesson_guide) [data-testid="stSidebarNav"] {{ order: 2; }}
.st-key-lesson_guide, .st-key-lesson_guide * {{ font-size: {16 * GUIDE_SCALE:.0f}px !important; }}
.st-key-lesson_guide {{ padding: 0.5rem !important; gap: 0.4rem !important; }}
</style>"""


SHORT = {
    "Download results (CSV)": "Results (CSV)",
    "Download config (JSON)": "Config (JSON)",
    "Download report": "Report (HTML)",
    "Vanilla AC samples/s": "Vanilla samples/s",
    "Columns": "Cols",
}
"""Projector mode's shorter labels, where the larger type would not fit the full one (the help texts say the rest)."""
BUTTON_ROW = [1.4, 1, 1, 1]
"""Projector mode's widths of the Train page's button row (Train, Pause, Step, Reset): Train's label is longest."""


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


def label(text: str, projector: bool | None = None) -> str:
    """`text`, or its shorter form (SHORT) in projector mode (this session's, unless `projector` says)."""
    return SHORT.get(text, text) if (on() if projector is None else projector) else text


def settings_and_charts(grid: str):
    """The Train page's two areas: a settings column beside the charts, or in projector mode the settings in a
    closed expander (its label names `grid`) above charts as wide as the page (the hall reads the charts; the
    lecturer opens the settings)."""
    if on():
        return st.expander(f"Settings: {grid}", icon=":material/tune:"), st.container()
    return st.columns([1, 3], gap="large")


def styled(fig):
    """`fig` restyled for the projector when the mode is on (else `fig` itself)."""
    return projector_figure(fig) if on() else fig
