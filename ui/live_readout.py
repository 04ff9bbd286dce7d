"""The Train page's progress readout, drawn and kept up to date by the page itself (`live_readout.js`): its
numbers come from the page's run while the training is paused or finished, and from the server's live feed
(`ui.live_feed`) while it trains, five times a second, without a rerun of the page."""

from __future__ import annotations

import functools
import pathlib
from collections.abc import Callable

import streamlit.components.v2 as components_v2

from .live_chart import served_path
from .live_feed import ROUTE, LiveFeed, readout

_HERE = pathlib.Path(__file__).parent
COMPONENT = "mac_lab_live_readout"


@functools.cache
def _component():
    return components_v2.component(
        COMPONENT, js=(_HERE / "live_readout.js").read_text(), css=(_HERE / "live_readout.css").read_text(),
        isolate_styles=False,
    )  # fmt: skip


def feed_url(feed: LiveFeed) -> str:
    """Where the page's poller asks for `feed` (under the server's base path)."""
    return served_path(f"{ROUTE}?token={feed.token}")


def show(feed: LiveFeed, running: bool, on_ended: Callable[[], None] | None = None) -> None:
    """The readout of `feed`'s trainer; while `running`, polled from the feed until the run ends, when
    `on_ended` is called and the fragment holding the readout reruns."""
    pace = feed.pace()
    data = {
        "readout": readout(feed.trainer, running, feed.view.projector, pace.sharing),
        "running": running,
        "url": feed_url(feed),
        "period": pace.progress_period(),
    }
    _component()(key="live_readout", data=data, on_ended_change=on_ended or (lambda: None), width="stretch")
