"""MAC Lab's server: the Streamlit app (every page runs `app_script.py`), the live feed's route and the downloads'.

`streamlit run app.py` serves it. The route `/live-feed` answers a training page's own poller with what the page
shows live (the progress readout, the live charts' new figures) outside Streamlit's script reruns: see
`ui/live_feed.py`. The route `/download` serves a session's results and report when they are asked for: see
`ui/downloads.py`.
"""

import streamlit as st
from starlette.routing import Route

from ui import downloads, live_feed

app = st.App(
    "app_script.py",
    routes=[Route(live_feed.ROUTE, live_feed.feed_route), Route(downloads.ROUTE, downloads.download_route)],
)
