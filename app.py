"""MAC Lab's server: the Streamlit app (every page runs `app_script.py`) and the live feed's route.

`streamlit run app.py` serves it. The route `/live-feed` answers a training page's own poller with what the page
shows live (the progress readout, the live charts' new figures) outside Streamlit's script reruns: see
`ui/live_feed.py`.
"""

import streamlit as st
from starlette.routing import Route

from ui.live_feed import ROUTE, feed_route

app = st.App("app_script.py", routes=[Route(ROUTE, feed_route)])
