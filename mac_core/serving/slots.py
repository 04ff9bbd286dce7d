"""The server's training slots and the background Worker that advances one session's Trainer in turns."""

from __future__ import annotations

import threading
import time

from mac_core.learning.trainer import Trainer


class TrainingSlots:
    """Turns on the cores, shared by every Worker of a server: at most `slots` train at any moment.

    A Worker trains in turns of about `Worker.chunk_seconds`, each one taken here first; waiting Workers
    are served first come, first served (a Worker that has just had a turn queues behind the others), so
    with more trainings than slots every one of them still moves, each a share of the speed, and the cores
    left over keep the web server and its pages responsive. The app keeps one of these per server process.
    """

    def __init__(self, slots: int):
        if slots < 1:
            raise ValueError(f"slots: at least 1, got {slots}")
        self.slots = slots
        self._cond = threading.Condition()
        self._queue: list[object] = []  # tickets waiting, oldest first
        self._busy = 0
        self._users: set[int] = set()  # Workers currently training (holding or waiting for turns)

    def join(self, worker) -> None:
        with self._cond:
            self._users.add(id(worker))

    def leave(self, worker) -> None:
        with self._cond:
            self._users.discard(id(worker))

    @property
    def trainings(self) -> int:
        """How many Workers are training (in a turn or waiting for one)."""
        with self._cond:
            return len(self._users)

    def take(self, stop: threading.Event) -> bool:
        """Wait for a turn (True), or until `stop` is set (False). Give the turn back with `give_back`."""
        ticket = object()
        with self._cond:
            self._queue.append(ticket)
            try:
                while self._busy >= self.slots or self._queue[0] is not ticket:
                    if stop.is_set():
                        return False
                    self._cond.wait(0.05)
                self._busy += 1
                return True
            finally:
                self._queue.remove(ticket)
                self._cond.notify_all()

    def give_back(self) -> None:
        with self._cond:
            self._busy -= 1
            self._cond.notify_all()


class Worker:
    """Advances a Trainer in a background thread until it is done, stopped, or its owner has gone.

    `iterations_per_second=None` runs at full speed, in chunks sized to last about `chunk_seconds`; a
    number throttles to that many iterations per second (each one recorded, for watching by eye).
    `alive` (optional) says whether the owner (a browser session) is still there; the worker stops once
    it has said no for `grace` seconds in a row. `threads` runs share the cores: 1 (the default) leaves a
    core to the web server and the browser, which on a 2-core machine keeps the page live. `slots` (a
    TrainingSlots shared by a server's Workers) makes each chunk wait for its turn on the cores.
    """

    def __init__(
        self,
        trainer: Trainer,
        iterations_per_second: float | None = None,
        alive=None,
        grace: float = 10.0,
        threads: int = 1,
        slots: TrainingSlots | None = None,
    ):
        self.trainer = trainer
        self.slots = slots
        self.threads = threads
        self.iterations_per_second = iterations_per_second
        self.alive = alive
        self.grace = grace
        self.chunk_seconds = 0.2
        self.error: str = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mac-lab-worker", daemon=True)

    def start(self) -> Worker:
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout: float | None = None) -> None:
        """Ask the thread to stop and wait for it (at most `timeout` seconds; None: until it has)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _owner_gone(self, last_seen: float) -> tuple[bool, float]:
        now = time.monotonic()
        if self.alive is None or self.alive():
            return False, now
        return now - last_seen > self.grace, last_seen

    def _loop(self) -> None:
        tr = self.trainer
        chunk = 20_000
        last_seen = time.monotonic()
        if self.slots is not None:
            self.slots.join(self)
        try:
            while not self._stop.is_set() and not tr.done:
                gone, last_seen = self._owner_gone(last_seen)
                if gone:
                    break
                if self.iterations_per_second:
                    tr.step()
                    self._stop.wait(1.0 / self.iterations_per_second)
                    continue
                if self.slots is not None and not self.slots.take(self._stop):
                    break
                crowded = self.slots is not None and self.slots.trainings > self.slots.slots
                turn = self.chunk_seconds / 2 if crowded else self.chunk_seconds  # shorter turns when sharing
                try:
                    t0, before = time.perf_counter(), tr.samples()
                    # a turn ends on time even when the cores turn slower than the last turn measured: the
                    # runs furthest behind go first, and the turn's time is checked between kernel calls
                    deadline = t0 + turn
                    tr.advance(
                        chunk,
                        should_stop=lambda deadline=deadline: self._stop.is_set() or time.perf_counter() > deadline,
                        workers=self.threads,
                    )
                    dt = time.perf_counter() - t0
                finally:
                    if self.slots is not None:
                        self.slots.give_back()
                active = max(1, sum(not tr.run_done(r) for r in tr.runs))
                rate = (tr.samples() - before) / max(dt, 1e-3)
                chunk = int(min(max(rate * turn / active, 1_000), 50_000_000))
        except Exception as e:  # a worker must never die silently: the page shows this
            self.error = f"{type(e).__name__}: {e}"
        finally:
            if self.slots is not None:
                self.slots.leave(self)
