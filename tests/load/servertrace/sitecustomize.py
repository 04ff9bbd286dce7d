"""Loaded by the app server when the load harness runs with `--server-trace` (this folder first on PYTHONPATH):
for every rerun request a page sends (a click, a fragment's timer), how long the server took to send that page
its first message back (the run picked up) and its first element (a delta: the effect sent), one line per
request in $MACLAB_SERVER_TRACE ("pickup_s delta_s"). It tells the server's share of a click-to-effect from
the browser's (`python tests/load/harness.py --server-trace`). With $MACLAB_WORKER_COUNT, it also counts the
server's Worker threads (`--protocol`)."""

import os
import threading
import time

from streamlit.runtime import app_session

_PATH = os.environ.get("MACLAB_SERVER_TRACE")
if _PATH:
    _out = open(_PATH, "a", buffering=1)  # noqa: SIM115 - open for the server's life
    _lock = threading.Lock()
    _asked: dict[int, list] = {}  # session -> [when its oldest open rerun request arrived, pickup seconds]
    _handle, _enqueue = app_session.AppSession.handle_backmsg, app_session.AppSession._enqueue_forward_msg

    def handle_backmsg(self, msg):
        if msg.WhichOneof("type") == "rerun_script":
            with _lock:
                _asked.setdefault(id(self), [time.monotonic(), None])
        return _handle(self, msg)

    def _enqueue_forward_msg(self, msg):
        now = time.monotonic()
        with _lock:
            open_ = _asked.get(id(self))
            if open_ is not None and open_[1] is None:
                open_[1] = now - open_[0]
            if open_ is not None and msg.WhichOneof("type") == "delta":
                del _asked[id(self)]
                _out.write(f"{open_[1]:.4f} {now - open_[0]:.4f}\n")
        return _enqueue(self, msg)

    app_session.AppSession.handle_backmsg = handle_backmsg
    app_session.AppSession._enqueue_forward_msg = _enqueue_forward_msg

# $MACLAB_WORKER_COUNT: every half second, how many Worker threads ("mac-lab-worker") the server has, in that
# file (the protocol load test reads it 15 s after every student has gone).
_COUNT = os.environ.get("MACLAB_WORKER_COUNT")
if _COUNT:

    def _count_workers():
        while True:
            n = sum(t.name == "mac-lab-worker" for t in threading.enumerate())
            with open(_COUNT + ".tmp", "w") as f:
                f.write(f"{n}\n")
            os.replace(_COUNT + ".tmp", _COUNT)
            time.sleep(0.5)

    threading.Thread(target=_count_workers, name="maclab-worker-count", daemon=True).start()

# $MACLAB_WS_LOG: one line per websocket the server closes for want of a pong (uvicorn's keepalive: a ping
# unanswered within server.websocketPingInterval), with the seconds since that ping was sent.
_WS_LOG = os.environ.get("MACLAB_WS_LOG")
if _WS_LOG:
    from uvicorn.protocols.websockets import websockets_sansio_impl as _ws

    _timeout = _ws.WebSocketsSansIOProtocol.keepalive_timeout

    def keepalive_timeout(self):
        with open(_WS_LOG, "a") as f:
            f.write(f"keepalive ping timeout after {self.loop.time() - self.ping_sent_at:.1f} s\n")
        return _timeout(self)

    _ws.WebSocketsSansIOProtocol.keepalive_timeout = keepalive_timeout
