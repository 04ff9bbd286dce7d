"""Streamlit-side helpers shared by the pages (session state, widgets). The maths lives in mac_core."""

# plotly's validators look pandas up lazily, in sys.modules: a script thread that finds it there half imported by
# another session's thread fails ("partially initialized module 'pandas' has no attribute 'Series'"), as when a
# class opens the app at once. Imported whole here, under this package's import lock, before any page draws.
import pandas  # noqa: F401
