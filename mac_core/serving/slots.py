"""The server's training slots and the background Worker that advances one session's Trainer in turns."""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

from mac_core.learning.trainer import Trainer


class TrainingSlots:
    """Turns on the cores, shared by every Worker of a server: at most `slots` train at any moment.

    A Worker trains in turns (`Worker.turn_seconds`), each one taken here first; waiting Workers are served
    first come, first served (a Worker that has just had a turn queues behind the others; one that has had none
    yet goes ahead of those, so a fresh Train shows its first samples at once), so with more
    trainings than slots every one of them still moves, each a share of the speed, and the cores left over
    keep the web server and its pages responsive. The app keeps one of these per server process.

    A waiting Worker sleeps until its turn is handed to it (or `wake` says its stop was asked): it never polls,
    so thirty waiting trainings cost the server's one interpreter nothing. `trainings` is read without a lock
    (every page's redraw asks it).
    """

    def __init__(self, slots: int):
        if slots < 1:
            raise ValueError(f"slots: at least 1, got {slots}")
        self.slots = slots
        self._lock = threading.Lock()
        self._queue: deque[_Ticket] = deque()  # waiting, oldest first
        self._busy = 0
        self._users: set[int] = set()  # Workers currently training (holding or waiting for turns)
        self._trainings = 0

    def join(self, worker) -> None:
        with self._lock:
            self._users.add(id(worker))
            self._trainings = len(self._users)

    def leave(self, worker) -> None:
        with self._lock:
            self._users.discard(id(worker))
            self._trainings = len(self._users)

    @property
    def trainings(self) -> int:
        """How many Workers are training (in a turn or waiting for one)."""
        return self._trainings

    def take(self, stop: threading.Event, first: bool = False) -> bool:
        """Wait for a turn (True), or until `stop` is set and `wake` called (False). Give it back with `give_back`.
        `first`: the Worker's first turn, queued ahead of every Worker that has had one."""
        with self._lock:
            if self._busy < self.slots and not self._queue:
                self._busy += 1
                return True
            ticket = _Ticket(threading.Condition(self._lock), stop, first)
            ahead = sum(1 for t in self._queue if t.first) if first else len(self._queue)
            self._queue.insert(ahead, ticket)
            while not ticket.granted and not stop.is_set():
                ticket.cond.wait()
            if ticket.granted:
                return True
            if ticket in self._queue:
                self._queue.remove(ticket)
            return False

    def give_back(self) -> None:
        """End a turn: the slot goes to the oldest waiting Worker (woken alone), else it is free."""
        with self._lock:
            while self._queue:
                ticket = self._queue.popleft()
                if not ticket.stop.is_set():
                    ticket.granted = True
                    ticket.cond.notify()
                    return
                ticket.cond.notify()  # a stopped waiter leaves; the slot goes on down the queue
            self._busy -= 1

    def wake(self, stop: threading.Event) -> None:
        """Wake the Worker waiting with `stop` (set): its `take` returns False at once."""
        with self._lock:
            for ticket in self._queue:
                if ticket.stop is stop:
                    ticket.cond.notify()

    def turn_seconds(self, longest: float, cycle: float = 1.0) -> float:
        """How long a turn lasts: `longest` while there are no more trainings than slots; when more share them,
        short enough that every training's turn comes round within `cycle` seconds (each student's numbers then
        move at least that often), but never under 20 ms (each turn costs some bookkeeping)."""
        n = self.trainings
        if n <= self.slots:
            return longest
        return max(0.02, min(longest, cycle * self.slots / n))


@dataclass(eq=False)
class _Ticket:
    cond: threading.Condition
    stop: threading.Event
    first: bool = False
    granted: bool = False


FIRST_CHUNK = 2_000
"""Samples per run of a Worker's first chunk: a few milliseconds, so a Train shows samples at once; later
chunks are sized by the speed measured (`Worker.chunk_seconds`)."""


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
        self.first_chunk = threading.Event()
        """Set once the first chunk has been trained (or the Worker has ended without one)."""
        self._thread = threading.Thread(target=self._loop, name="mac-lab-worker", daemon=True)

    def start(self) -> Worker:
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    @property
    def stop_asked(self) -> bool:
        """Whether `stop` has been called (a Pause, Step or Reset), as against the thread ending by itself."""
        return self._stop.is_set()

    def stop(self, timeout: float | None = None) -> None:
        """Ask the thread to stop and wait for it (at most `timeout` seconds; None: until it has)."""
        self._stop.set()
        if self.slots is not None:
            self.slots.wake(self._stop)
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _owner_gone(self, last_seen: float) -> tuple[bool, float]:
        now = time.monotonic()
        if self.alive is None or self.alive():
            return False, now
        return now - last_seen > self.grace, last_seen

    def _loop(self) -> None:
        tr = self.trainer
        chunk = FIRST_CHUNK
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
                    self.first_chunk.set()
                    self._stop.wait(1.0 / self.iterations_per_second)
                    continue
                if self.slots is not None and not self.slots.take(self._stop, first=not self.first_chunk.is_set()):
                    break
                # shorter turns when sharing: every training's turn comes round within a second
                turn = self.slots.turn_seconds(self.chunk_seconds) if self.slots is not None else self.chunk_seconds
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
                self.first_chunk.set()
        except Exception as e:  # a worker must never die silently: the page shows this
            self.error = f"{type(e).__name__}: {e}"
        finally:
            self.first_chunk.set()
            if self.slots is not None:
                self.slots.leave(self)
