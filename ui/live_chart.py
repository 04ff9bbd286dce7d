"""Live charts: a plotly figure drawn by plotly.js in the page and updated in place.

Streamlit 1.68's `st.plotly_chart` computes its element's id from the figure, so every changed figure is a new
element and the browser builds the chart afresh (190–440 ms of the browser's CPU per chart per redraw). `chart`
sends the same figure, as plotly's JSON, to a small `st.components.v2` component under a fixed key: the
component stays mounted and hands each new figure to `Plotly.react`, which changes only what changed.

plotly.js comes from the installed plotly package (the file `plotly.io` inlines in offline HTML), served by
this server once per page load and cached by the browser; nothing is fetched from any other host. The
component lays the figure out with Streamlit's own plotly theme (font, greys, background, margins), read
from the page's theme variables, so a chart looks as `st.plotly_chart` drew it.
"""

from __future__ import annotations

import functools
import pathlib

import plotly
import plotly.graph_objects as go
import streamlit as st
import streamlit.components.v1 as components_v1
import streamlit.components.v2 as components_v2

PLOTLY_DIR = pathlib.Path(plotly.__file__).parent / "package_data"
"""Where the installed plotly package keeps plotly.min.js."""

_JS = (pathlib.Path(__file__).parent / "live_chart.js").read_text()


@functools.cache
def _component():
    return components_v2.component("mac_lab_live_plotly", js=_JS, isolate_styles=False)


def served_path(path: str) -> str:
    """`path` (from the server's root, e.g. "/download?…") under the server's base path."""
    base = st.get_option("server.baseUrlPath").strip("/")
    return ("/" + base if base else "") + path


@functools.cache
def _plotly_js_url() -> str:
    """Where this server serves plotly.min.js (a path component of the installed plotly package, registered once
    per server process: each registration inspects the calling module's source file, 2 ms a chart)."""
    served = components_v1.declare_component("plotly_js", path=str(PLOTLY_DIR))
    return served_path(f"/component/{served.name}/plotly.min.js")


def figure_json(fig: go.Figure) -> str:
    """What `chart` sends of a figure: plotly's JSON of it."""
    return fig.to_json()


def chart(fig: go.Figure | str, key: str, static: bool = False, where=None, stamp: float = 0.0) -> None:
    """Draw `fig` (a figure, or its `figure_json`) under the element key `key`; a later call with the same key
    updates the chart in place, and so does a figure for `key` that the page's live feed brings (`ui.live_feed`).

    `static`: no hover or zoom (plotly's staticPlot; cheaper while the chart redraws several times a second).
    `where`: a container or column to draw in (default: the current one).
    `stamp`: when the figure was built (the server's monotonic clock): a figure older than the one drawn is not
    drawn (a rerun of the page may send one that the feed has already replaced)."""
    config = {"displaylogo": False, "staticPlot": bool(static), "responsive": True}
    data = {
        "figure": fig if isinstance(fig, str) else figure_json(fig),
        "config": config,
        "plotly": _plotly_js_url(),
        "name": key,
        "stamp": stamp,
    }
    if where is None:
        _component()(key=key, data=data, width="stretch", height="content")
    else:
        with where:
            _component()(key=key, data=data, width="stretch", height="content")
