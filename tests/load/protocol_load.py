"""K protocol-level students (protocol.Student) training at once against one app server: the server's side measured.

    python tests/load/harness.py --protocol --sessions 30 [--seconds 30]

Every student opens the Train page on paper-10x10 with both methods (5 seeds, a budget that outlasts the test),
presses Train, is watched for `seconds`, presses Pause, then Reset, then leaves. Measured, each with the host's
clock (`time.monotonic()`, all students in this one process):
- Train click-to-effect: click sent -> the first delta showing samples processed (> 0), or the server's
  "wait" notice (a server at its MACLAB_MAX_TRAININGS cap);
- Pause click-to-effect: click sent -> the "paused" label and the number's last change, whichever is later;
- each student's longest readout gap while training (the time the number stayed unchanged), and samples/s;
- worker threads left 15 s after all have gone (counted inside the server: servertrace/sitecustomize.py);
- the server's CPU, RSS and threads, this process's CPU (the students) and what the rest of the host took;
- exception elements, error alerts and websockets closed by the server.
"""

from __future__ import annotations

import asyncio
import os
import pathlib
import time

from procfs import proc_status
from protocol import Student
from protocol import run as run_async

TICK = os.sysconf("SC_CLK_TCK")
WORKER = "mac-lab-worker"


def host_busy() -> tuple[float, float]:
    """(busy CPU seconds of the whole host, seconds of all CPUs) from /proc/stat."""
    f = [int(x) for x in pathlib.Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = f[3] + f[4]
    return (sum(f[:8]) - idle) / TICK, sum(f[:8]) / TICK


def cpu_of(pid: int) -> float:
    try:
        fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK


class CpuMeter:
    """Cores used between `start()` and `stop()`: the server, this process (the students), the host, the rest."""

    def __init__(self, server_pid: int):
        self.pid = server_pid

    def _read(self):
        return time.monotonic(), cpu_of(self.pid), cpu_of(os.getpid()), host_busy()[0]

    def start(self):
        self._t0 = self._read()
        return self

    def stop(self) -> dict[str, float]:
        t1 = self._read()
        wall = t1[0] - self._t0[0]
        server, students, host = ((b - a) / wall for a, b in zip(self._t0[1:], t1[1:], strict=True))
        return {"server": server, "students": students, "host": host, "others": max(0.0, host - server - students)}


def worker_threads(path: pathlib.Path) -> int | None:
    """The server's live Worker threads, as its servertrace hook last wrote them (None: no hook)."""
    try:
        text = path.read_text().split()
    except OSError:
        return None
    return int(text[0]) if text else None


async def until(predicate, timeout: float, what: str, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        await asyncio.sleep(interval)


def _train_effect(s: Student, since: float):
    seen = next((t for t, n in s.numbers if n > 0 and t >= since), None)
    waited = s.waited(since)
    return min(x for x in (seen, waited) if x is not None) if seen or waited else None


async def _run(url: str, pid: int, sessions: int, seconds: float, query: str, workers_file: pathlib.Path) -> dict:
    out: dict = {"sessions": sessions}
    # the idle reference: one student opens the page, steps once (the compiled kernels are loaded, the page's
    # watchers started) and leaves; then the server's threads are counted
    s = await Student(url, query=query).start()
    await s.click("train_step")
    await until(lambda: s.numbers, 120, "the idle reference's Step")
    await s.click("train_reset")
    t = time.monotonic()
    await until(lambda: any("Press" in b for tt, _, b in s.alerts if tt > t), 60, "the idle reference's Reset")
    await s.close()
    await asyncio.sleep(1.5)
    out["threads_idle"] = proc_status(pid)["Threads"]
    out["rss_idle_mb"] = proc_status(pid)["VmRSS"] / 1024

    students = [Student(url, query=query) for _ in range(sessions)]
    await asyncio.gather(*(st.start() for st in students))
    await asyncio.gather(*(st.wait_for_button("train_start") for st in students))
    await until(lambda: all(st.finished.is_set() for st in students), 120, "every page's first run")
    out["rss_open_mb"] = proc_status(pid)["VmRSS"] / 1024

    meter = CpuMeter(pid).start()
    t_train = await asyncio.gather(*(st.click("train_start") for st in students))
    seen = await asyncio.gather(
        *(
            until(lambda st=st, t=t: _train_effect(st, t), 180, f"student {i}'s Train to take effect")
            for i, (st, t) in enumerate(zip(students, t_train, strict=True))
        )
    )
    out["train_effect"] = [b - a for a, b in zip(t_train, seen, strict=True)]
    out["train_drawn"] = [  # click -> the page drawn again (the readout says "running"), before any number moved
        next((t for t, lb in st.labels if t >= t0 and "running" in lb), t1) - t0
        for st, t0, t1 in zip(students, t_train, seen, strict=True)
    ]
    out["waited"] = sum(st.waited(t) is not None for st, t in zip(students, t_train, strict=True))

    rss, threads = [], []
    t_watch = time.monotonic()
    while time.monotonic() < t_watch + seconds:
        await asyncio.sleep(0.5)
        st_ = proc_status(pid)
        rss.append(st_["VmRSS"] / 1024)
        threads.append(st_["Threads"])
    t_end = time.monotonic()
    out["cpu_training"] = meter.stop()
    out["rss_train_mb"] = max(rss)
    out["threads_train"] = max(threads)
    gaps, rates = [], []
    for st, t0 in zip(students, seen, strict=True):
        changes = [t for t, _ in st.numbers if t0 <= t <= t_end]
        times = [t0, *changes, t_end]
        gaps.append(max(b - a for a, b in zip(times, times[1:], strict=False)))
        inside = [(t, n) for t, n in st.numbers if t_watch <= t <= t_end]
        if len(inside) >= 2:
            rates.append((inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0]))
        else:
            rates.append(0.0)
    out["gap"] = gaps
    out["feed_answer"] = [b - a for st in students for a, b in st.polls if t_watch <= a <= t_end]
    out["samples_per_s"] = rates

    meter = CpuMeter(pid).start()
    t_pause = await asyncio.gather(*(st.click("train_pause") for st in students))

    def paused(st, t):
        return next((tt for tt, lb in st.labels if tt >= t and "paused" in lb), None)

    label_seen = await asyncio.gather(
        *(
            until(lambda st=st, t=t: paused(st, t), 180, f"student {i}'s Pause to take effect")
            for i, (st, t) in enumerate(zip(students, t_pause, strict=True))
        )
    )
    await asyncio.sleep(2.0)  # the number must then stay put
    pause_effect, moved = [], 0
    for st, t, lb in zip(students, t_pause, label_seen, strict=True):
        last = max([tt for tt, _ in st.numbers if tt >= t], default=t)
        moved += time.monotonic() - last < 1.5
        pause_effect.append(max(lb, last) - t)
    out["pause_effect"] = pause_effect
    out["moved_after_pause"] = moved
    out["cpu_pause"] = meter.stop()

    t_reset = await asyncio.gather(*(st.click("train_reset") for st in students))
    await asyncio.gather(
        *(
            until(lambda st=st, t=t: any("Press" in b for tt, _, b in st.alerts if tt >= t), 120, "Reset")
            for st, t in zip(students, t_reset, strict=True)
        )
    )
    out["errors"] = [e for st in students for e in st.errors()]
    out["closed"] = [st.closed_by_server for st in students if st.closed_by_server]
    out["messages"] = sum(st.messages for st in students)
    out["mb_in"] = sum(st.bytes_in for st in students) / 1e6
    await asyncio.gather(*(st.close() for st in students))
    await asyncio.sleep(15.0)
    out["threads_after"] = proc_status(pid)["Threads"]
    out["workers_after"] = worker_threads(workers_file)
    return out


def run_protocol_load(url: str, proc, sessions: int, seconds: float, query: str, workers_file: pathlib.Path) -> dict:
    return run_async(_run(url, proc.pid, sessions, seconds, query, workers_file))


def percentile(values, q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(-(-q * len(v) // 1)) - 1))]


def stats(name: str, v, unit: str = "s", digits: int = 2) -> str:
    q = [percentile(v, 0.5), percentile(v, 0.95), max(v)]
    return f"{name:<34} p50 {q[0]:7.{digits}f} {unit}  p95 {q[1]:7.{digits}f} {unit}  max {q[2]:7.{digits}f} {unit}"


def cpu_line(name: str, c: dict) -> str:
    return (
        f"{name:<34} server {c['server']:.2f}, students (this process) {c['students']:.2f}, "
        f"other processes {c['others']:.2f}, host {c['host']:.2f} of {os.cpu_count()}"
    )


def protocol_summary(r: dict) -> str:
    rates = r["samples_per_s"]
    mean = sum(rates) / len(rates)
    ratios = [x / mean if mean else 0.0 for x in rates]
    return "\n".join(
        [
            f"K = {r['sessions']} protocol-level students (paper-10x10, both methods x 5 seeds each)",
            stats("Train click-to-effect", r["train_effect"])
            + (f"  ({r['waited']} told to wait)" if r["waited"] else ""),
            stats("  (click -> 'running' drawn)", r["train_drawn"]),
            stats("the live feed's answer (training)", r["feed_answer"]),
            stats("Pause click-to-effect", r["pause_effect"])
            + (f"  ({r['moved_after_pause']} still moving)" if r["moved_after_pause"] else ""),
            stats("longest readout gap (per student)", r["gap"]),
            f"{'samples/s per student':<34} mean {mean:,.0f}, min {min(rates):,.0f} = {min(ratios):.2f} of the mean "
            f"({sum(x < 1 / 3 for x in ratios)} under 1/3), total {sum(rates):,.0f}",
            f"{'server RSS':<34} idle {r['rss_idle_mb']:.0f} MB, {r['sessions']} open {r['rss_open_mb']:.0f} MB, "
            f"training max {r['rss_train_mb']:.0f} MB",
            f"{'server threads':<34} idle {r['threads_idle']}, training max {r['threads_train']}, 15 s after all "
            f"left {r['threads_after']}; worker threads left {r['workers_after']}",
            cpu_line("CPU (cores) while training", r["cpu_training"]),
            cpu_line("CPU (cores) from Pause on", r["cpu_pause"]),
            f"{'messages to the students':<34} {r['messages']:,} ({r['mb_in']:.1f} MB)",
            f"{'errors':<34} exceptions/error alerts {len(r['errors'])}, websockets closed by the server "
            f"{len(r['closed'])}" + (f": {r['errors'][:3]} {r['closed'][:3]}" if r["errors"] or r["closed"] else ""),
        ]
    )
