"""K browser sessions training at once against one app server on loopback, measured from the pages.

    python tests/load/harness.py --sessions 10 [--seconds 20] [--browser-nice 5] [--server-trace] [--json]
    python tests/load/harness.py --protocol --sessions 30 [--seconds 30]   # protocol-level students (protocol_load.py)

`tests/load/test_load.py` runs the same with K = $LOAD_SESSIONS (3 by default, as in CI).

Each session is its own browser context (its own Streamlit session) in one headless Chromium. Every
session opens the Train page on paper-10x10 with both methods (5 seeds, a budget that outlasts the test),
presses Train, is watched, presses Pause, then Reset, then closes. Measured with the page's own clock:
- Train click-to-effect: click -> the progress number first shows samples processed (> 0);
- Pause click-to-effect: click -> "paused" shown and the number's last change, whichever is later;
- the longest freeze: the longest time the progress number stayed unchanged while training;
- websocket (re)connections per page, exception boxes and frontend errors ("Bad delta path index");
- samples/s in total (sum over sessions of the number's growth), the server's RSS and thread count,
  and the CPU time of the server against Chromium's processes during the watch;
- with `--server-trace`, inside the server (servertrace/sitecustomize.py), each rerun request's time to be
  picked up and to its first element sent: the server's share of a click-to-effect, the rest the browser's.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import sys
import time
import urllib.request

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "e2e"))
# the app's and Chromium's start-up, shared with the browser tests (the load tests import them from here)
from procfs import proc_status
from st_browser import ARTIFACTS, ROOT, click_at, free_port, in_thread, launch, poll, record_errors, serve  # noqa: E402, F401

QUERY = "map=paper-10x10&method=both&budget=1000000000&v=2"  # a link of this version (links.LINK_VERSION)
"""The default experiment (paper-10x10, both methods, 5 seeds) with a budget no test outlasts."""
TICK = os.sysconf("SC_CLK_TCK")

# In every page: each change of the progress number and of the progress label, with performance.now().
# A MutationObserver sees every DOM update; a 50 ms timer backs it up.
RECORDER = """() => {
    const rec = {num: [], label: [], lastN: null, lastL: null, errors: []};
    const check = () => {
        const t = performance.now();
        const el = document.querySelector('.st-key-progress .mac-lab-metric-value');
        const n = el ? el.textContent.trim() : null;
        if (n !== rec.lastN) { rec.num.push([t, n]); rec.lastN = n; }
        const lb = document.querySelector('.st-key-progress .mac-lab-progress');
        const l = lb ? lb.textContent.trim() : null;
        if (l !== rec.lastL) { rec.label.push([t, l]); rec.lastL = l; }
    };
    rec.obs = new MutationObserver(check);
    rec.obs.observe(document.body, {subtree: true, childList: true, characterData: true});
    rec.timer = setInterval(check, 50);
    window.__rec = rec;
}"""
READ = "() => ({now: performance.now(), num: window.__rec.num, label: window.__rec.label})"


def cpu_seconds(pids) -> float:
    """utime + stime of these processes, in seconds (a process that has gone counts 0)."""
    total = 0
    for pid in pids:
        try:
            fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / TICK


def descendants(root: int) -> list[int]:
    """Every process below `root` (by parent pid)."""
    parent = {}
    for d in pathlib.Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parent[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, frontier = [], [root]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


def renice(pid: int, nice: int) -> None:
    """Every thread of process `pid` at niceness `nice` (setpriority on a pid sets its main thread only; a
    thread started later takes its starter's niceness)."""
    for task in pathlib.Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, ValueError):
            os.setpriority(os.PRIO_PROCESS, int(task.name), nice)


def fetch_static(url: str) -> None:
    with urllib.request.urlopen(url + "/", timeout=10) as r:
        r.read()


def _number(text) -> int | None:
    text = (text or "").replace(",", "").strip()
    return int(text) if text.isdigit() else None


def percentile(values, q: float) -> float:
    """The q-quantile (0..1) by the nearest-rank rule (p95 of 3 values is the largest)."""
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(-(-q * len(v) // 1)) - 1))]


def run_load(browser, url: str, proc, sessions: int, seconds: float, browser_nice: int = 0) -> dict:
    """Drive `sessions` sessions through Train, a watch of `seconds`, Pause, Reset and close; the figures.

    `browser_nice` > 0 runs Chromium's processes at that niceness: the server first on the cores, as when a
    class's browsers run on the students' machines."""
    out: dict = {"sessions": sessions}

    def new_page(ctx):
        pg = ctx.new_page()
        pg.set_default_timeout(120_000)
        pg.__dict__["_ws"] = 0

        def on_ws(_ws, pg=pg):
            pg.__dict__["_ws"] += 1

        pg.on("websocket", on_ws)
        record_errors(pg)  # reported with a session that times out
        return pg

    # the idle reference: one session opens the page, steps once (the compiled kernels are now loaded, the
    # page's watchers started) and leaves; then the server's threads are counted
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = new_page(ctx)
    pg.goto(f"{url}/train?{QUERY}")
    pg.locator(".st-key-train_step button").first.click()
    pg.locator(".st-key-progress .mac-lab-metric-value").first.wait_for()
    pg.locator(".st-key-train_reset button").first.click()
    pg.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
    ctx.close()
    time.sleep(1.0)
    fetch_static(url)
    out["threads_idle"] = proc_status(proc.pid)["Threads"]
    out["rss_idle_mb"] = proc_status(proc.pid)["VmRSS"] / 1024

    contexts = [browser.new_context(viewport={"width": 1400, "height": 1000}) for _ in range(sessions)]
    pages = [new_page(c) for c in contexts]
    for pg in pages:
        pg.goto(f"{url}/train?{QUERY}")
    for pg in pages:
        pg.locator(".st-key-train_start button").first.wait_for()
        pg.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
        pg.evaluate(RECORDER)
    out["rss_open_mb"] = proc_status(proc.pid)["VmRSS"] / 1024

    chromium = [p for p in descendants(os.getpid()) if p != proc.pid and p not in descendants(proc.pid)]
    out["browser_nice"] = browser_nice
    for pid in chromium if browser_nice else []:
        renice(pid, browser_nice)
    cpu0 = (cpu_seconds([proc.pid]), cpu_seconds(chromium), time.monotonic())
    t_train = [click_at(pg, ".st-key-train_start button") for pg in pages]

    def first_samples(i):
        rec = pages[i].evaluate(READ)
        return next((t for t, n in rec["num"] if (_number(n) or 0) > 0 and t >= t_train[i]), None)

    def each(step, since, name):
        """`step(i)` for every session in turn; a session whose step times out is reported with what it shows."""
        results = []
        for i in range(sessions):
            try:
                results.append(step(i))
            except AssertionError as e:
                raise AssertionError(
                    f"session {i}: {e}; {what_it_shows(pages[i], since[i], f'load-{name}-{i}.png')}"
                ) from None
        return results

    def watch(predicate, what, since, name):
        return each(lambda i: poll(lambda: predicate(i), 120, f"session {i} to {what}"), since, name)

    train_seen = watch(first_samples, "train", t_train, "train")
    out["train_effect"] = [(seen - t) / 1000 for seen, t in zip(train_seen, t_train, strict=True)]

    rss, threads = [], []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.5)
        st = proc_status(proc.pid)
        rss.append(st["VmRSS"] / 1024)
        threads.append(st["Threads"])
    cpu1 = (cpu_seconds([proc.pid]), cpu_seconds(chromium), time.monotonic())
    recs = [pg.evaluate(READ) for pg in pages]
    freezes, rates = [], []
    for rec, seen in zip(recs, train_seen, strict=True):
        nums = [(t, _number(n)) for t, n in rec["num"] if t >= seen and _number(n) is not None]
        times = [t for t, _ in nums] + [rec["now"]]
        freezes.append(max(b - a for a, b in zip(times, times[1:], strict=False)) / 1000)
        if len(nums) >= 2:
            rates.append((nums[-1][1] - nums[0][1]) / ((nums[-1][0] - nums[0][0]) / 1000))
    out["freeze"] = freezes
    out["samples_per_s"] = sum(rates)
    out["rss_train_mb"] = max(rss)
    out["threads_train"] = max(threads)
    wall = cpu1[2] - cpu0[2]
    out["cpu_server"] = (cpu1[0] - cpu0[0]) / wall
    out["cpu_browser"] = (cpu1[1] - cpu0[1]) / wall
    print(
        f"while training: {dict((k, out[k]) for k in ('train_effect', 'freeze', 'cpu_server', 'cpu_browser'))}",
        file=sys.stderr,
        flush=True,
    )

    t_pause = each(lambda i: click_at(pages[i], ".st-key-train_pause button"), t_train, "pause-click")

    def paused_at(i):
        rec = pages[i].evaluate(READ)
        return next((t for t, lb in rec["label"] if t >= t_pause[i] and lb and "paused" in lb), None)

    label_seen = watch(paused_at, "pause", t_pause, "pause")
    time.sleep(2.0)  # the number must then stay put
    pause_effect = []
    for i, pg in enumerate(pages):
        rec = pg.evaluate(READ)
        last_change = max([t for t, _ in rec["num"] if t >= t_pause[i]], default=t_pause[i])
        assert rec["now"] - last_change > 1500, f"session {i}: the number still changed after Pause"
        pause_effect.append((max(label_seen[i], last_change) - t_pause[i]) / 1000)
    out["pause_effect"] = pause_effect

    out["exceptions"] = sum(pg.locator('[data-testid="stException"]').count() for pg in pages)
    out["frontend_errors"] = sum(pg.get_by_text("Bad delta path index").count() for pg in pages)
    out["reconnects"] = sum(pg.__dict__["_ws"] - 1 for pg in pages)
    for pg in pages:
        click_at(pg, ".st-key-train_reset button")
    for pg in pages:
        pg.locator('[data-testid="stAlertContentInfo"]', has_text="Press").first.wait_for()
    for c in contexts:
        c.close()
    t_close = time.monotonic()

    def back_to_idle():
        # the web server keeps idle worker threads for 10 s and retires them when it next serves a file
        fetch_static(url)
        return proc_status(proc.pid)["Threads"] <= out["threads_idle"]

    with contextlib.suppress(AssertionError):
        poll(back_to_idle, 45, "threads back to idle", interval=1.0)
    out["threads_back_s"] = time.monotonic() - t_close
    out["threads_after"] = proc_status(proc.pid)["Threads"]
    return out


def what_it_shows(page, since: float, screenshot: str) -> str:
    """For a failure: the page's progress labels and numbers since `since` (page time), its uncaught errors
    (a lost websocket shows here as "Cannot send rerun backMessage when disconnected") and a screenshot."""
    rec = page.evaluate(READ)
    labels = [(round((t - since) / 1000, 1), lb) for t, lb in rec["label"] if t >= since - 2000]
    nums = [(round((t - since) / 1000, 1), n) for t, n in rec["num"] if t >= since - 2000]
    page.screenshot(path=str(ARTIFACTS / screenshot), full_page=True)
    errors = page.__dict__.get("_errors", [])
    return (
        f"labels since the click (s, text): {labels[-6:]}; numbers: {nums[:3]} ... {nums[-3:]}; "
        f"errors: {errors[:5]}; see artifacts/{screenshot}"
    )


def stats(name: str, v, digits: int = 2) -> str:
    """One line of the summary: `name`, then p50, p95 and max of the seconds `v`."""
    q = [percentile(v, 0.5), percentile(v, 0.95), max(v)]
    return f"{name:<28} p50 {q[0]:6.{digits}f} s  p95 {q[1]:6.{digits}f} s  max {q[2]:6.{digits}f} s"


def summary(r: dict) -> str:
    return "\n".join(
        [
            f"K = {r['sessions']} sessions (paper-10x10, both methods x 5 seeds each)",
            stats("Train click-to-effect", r["train_effect"]),
            stats("Pause click-to-effect", r["pause_effect"]),
            stats("readout freeze (per session)", r["freeze"]),
            f"{'samples/s in total':<28} {r['samples_per_s']:,.0f}",
            f"{'server RSS':<28} idle {r['rss_idle_mb']:.0f} MB, {r['sessions']} open {r['rss_open_mb']:.0f} MB, "
            f"training max {r['rss_train_mb']:.0f} MB",
            f"{'server threads':<28} idle {r['threads_idle']}, training max {r['threads_train']}, after close "
            f"{r['threads_after']} ({r['threads_back_s']:.1f} s)",
            f"{'CPU (cores) while training':<28} server {r['cpu_server']:.2f}, Chromium {r['cpu_browser']:.2f}"
            + (f" (Chromium at nice {r['browser_nice']})" if r.get("browser_nice") else ""),
            f"{'errors':<28} exceptions {r['exceptions']}, 'Bad delta path index' {r['frontend_errors']}, "
            f"websocket reconnects {r['reconnects']}",
        ]
    )


def server_trace(path: pathlib.Path) -> str:
    """The server's side of every rerun request (`--server-trace`): pickup and first element sent."""
    rows = [tuple(map(float, line.split())) for line in path.read_text().splitlines() if line.strip()]
    if not rows:
        return "server trace: no requests recorded"
    pickup, delta = [r[0] for r in rows], [r[1] for r in rows]
    return "\n".join(
        [
            f"server, {len(rows)} rerun requests (clicks and fragment timers):",
            stats("  request -> run picked up", pickup, 3),
            stats("  request -> first element", delta, 3),
        ]
    )


if __name__ == "__main__":
    import argparse

    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=20.0, help="how long to watch them train")
    ap.add_argument(
        "--server-trace",
        action="store_true",
        help="also time, inside the server, each rerun request's pickup and first element sent (servertrace/)",
    )
    ap.add_argument(
        "--json", action="store_true", help="print the figures as one line of JSON (for `bench --classroom`)"
    )
    ap.add_argument(
        "--protocol",
        action="store_true",
        help="students that speak Streamlit's websocket protocol (protocol_load.py) instead of Chromium pages",
    )
    ap.add_argument(
        "--browser-nice",
        type=int,
        default=0,
        help="run Chromium at this niceness (e.g. 19): the server first, as with browsers elsewhere",
    )
    args = ap.parse_args()
    trace = ARTIFACTS / "load-server-trace.txt"
    env = {}
    if args.protocol:
        from protocol_load import protocol_summary, run_protocol_load

        count = ARTIFACTS / "load-worker-count.txt"
        count.unlink(missing_ok=True)
        here = pathlib.Path(__file__).resolve().parent / "servertrace"
        env = {
            "MACLAB_WORKER_COUNT": str(count),
            "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")]),
        }
        with serve(env=env, log_name="load-streamlit.log") as (url, proc):
            figures = run_protocol_load(url, proc, args.sessions, args.seconds, QUERY, count)
            print(json.dumps(figures) if args.json else protocol_summary(figures), flush=True)
        sys.exit(0)
    # the server logs each websocket it closes for want of a pong (servertrace/sitecustomize.py)
    ws_log = ARTIFACTS / "load-keepalive.txt"
    ws_log.unlink(missing_ok=True)
    here = pathlib.Path(__file__).resolve().parent / "servertrace"
    env = {"MACLAB_WS_LOG": str(ws_log), "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")])}
    if args.server_trace:
        trace.unlink(missing_ok=True)
        env["MACLAB_SERVER_TRACE"] = str(trace)
    with sync_playwright() as pw, serve(env=env, log_name="load-streamlit.log") as (url, proc):
        browser = launch(pw)
        try:
            figures = run_load(browser, url, proc, args.sessions, args.seconds, args.browser_nice)
            print(json.dumps(figures) if args.json else summary(figures), flush=True)
        finally:
            browser.close()
            closes = ws_log.read_text().splitlines() if ws_log.exists() else []
            print(
                f"{'server keepalive closes':<28} {len(closes)} {closes[:3]}",
                flush=True,
                file=sys.stderr if args.json else sys.stdout,
            )  # --json: stdout is the figures' one line
            if args.server_trace:
                print(server_trace(trace), flush=True)
