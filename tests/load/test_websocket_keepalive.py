"""A page whose browser falls behind keeps its websocket.

Streamlit 1.68 serves with Uvicorn, which pings every websocket every `server.websocketPingInterval` seconds and
closes it ("1011 keepalive ping timeout") when the pong has not come back within as many seconds again (30 by
default). A ping queues behind the deltas already sent: a Chromium page that is a few tens of seconds behind
(ten pages on two cores, each mounting charts) reads it, and pongs, only once it has drained what came before,
so the server dropped its websocket and the page reconnected, losing its widgets' pending state. The app's
.streamlit/config.toml sets the interval to 120 s.

Here a client opens the Train page and then stops reading (its websockets library stops reading the socket
once a few messages are queued, as Chromium's network service does for a busy page), past the default interval
and timeout; the server must not close the websocket, and the client then reads everything and is answered.
"""

from __future__ import annotations

import asyncio
import time

import pytest
from harness import QUERY, serve
from protocol import Student
from protocol import run as run_async
from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg
from websockets.asyncio.client import connect

pytestmark = [pytest.mark.load]
DEAF = 75.0
"""Seconds without reading: past a ping at 30 s and its 30 s timeout (Uvicorn's defaults)."""


async def _deaf_then_read(url: str) -> tuple[bool, int]:
    ws = await connect(
        url.replace("http://", "ws://") + "/_stcore/stream",
        subprotocols=["streamlit", "PLACEHOLDER_AUTH_TOKEN"],
        max_queue=4,
        ping_interval=None,
    )
    first = BackMsg()
    first.rerun_script.query_string, first.rerun_script.page_name = QUERY, "train"
    await ws.send(first.SerializeToString())
    await asyncio.sleep(DEAF)  # nothing read: after 4 queued messages the library stops reading the socket
    got, closed = 0, False
    try:
        while True:  # the backlog, until the line is quiet (a close frame behind it raises)
            try:
                await asyncio.wait_for(ws.recv(), timeout=3)
                got += 1
            except TimeoutError:
                break
        again = BackMsg()
        again.rerun_script.query_string, again.rerun_script.page_name = QUERY, "train"
        await ws.send(again.SerializeToString())
        while (
            ForwardMsg.FromString(await asyncio.wait_for(ws.recv(), timeout=30)).WhichOneof("type") != "script_finished"
        ):
            got += 1
    except Exception:  # ConnectionClosed: the server dropped it
        closed = True
    await ws.close()
    return closed, got


def test_a_page_that_falls_behind_keeps_its_websocket():
    with serve(log_name="load-keepalive-streamlit.log") as (url, _proc):
        t0 = time.monotonic()
        closed, got = run_async(_deaf_then_read(url))
        assert time.monotonic() - t0 >= DEAF
        assert not closed, f"the server closed the websocket of a page that read nothing for {DEAF:.0f} s"
        assert got > 40

        async def still_served():  # and the server still serves other sessions
            s = await Student(url, query=QUERY).start()
            await s.wait_for_button("train_start", timeout=60)
            await s.close()
            return s.closed_by_server

        assert run_async(still_served()) == ""
