"""Figures of the running app, measured in a real (headless Chromium) browser. Not a test: run it by hand.

    python tests/e2e/measure.py [--port N] [--seconds 10] [--clicks 8] [--quick] [--app DIR]

It starts `streamlit run app.py` as the browser tests do (`st_browser.serve`, without filling numba's cache
first), then prints
- cold start: server start to /_stcore/health, and to the first rendered page;
- time to first render of the Train page (sidebar click, and a direct load of /train);
- while the default config trains (both methods × 5 seeds on paper-10x10, on a budget that outlasts the watch)
  for about `--seconds`:
  redraws per second of the main chart and of the progress number, and samples/s in total (from the
  progress number over time);
- while it trains, the CPU spent by this Chromium (its process tree, nothing else's), by the server, and by the
  rest of the host (a shared machine: the other processes' load makes every figure here noisier); the longest
  time the progress number stayed frozen after the first 2 s; beside it the machine's floor, measured first: the
  same Chromium on a plain page (no Streamlit) whose text changes 5 times a second, and the Train page's CPU as a
  multiple of it (headless Chromium paints in software here: a laptop's GPU takes much of a frame's cost);
- click-to-effect of Train (click -> the label says running) and Pause (click -> the label says paused) over
  `--clicks` rounds (p50 / p95 / max), and the browser's CPU for a Pause click and for a Step click (paused: it
  draws the Step box), click -> the page idle again, the same p50 / p95 / max (a click reruns the buttons'
  column, not the whole page);
- Pause latency: from the click to the last change of the progress number, and to the "paused" label;
- the server's RSS (VmRSS of /proc/<pid>/status) before any session, with one session training, and with
  three sessions open (and all three training), hence an estimate of the memory per session.

Every time below is measured with the page's own clock (performance.now), at each change of the page. `--quick` skips
the cold start and the three-session memory figures; `--app DIR` serves another checkout's app.py (e.g. a
worktree of an older commit, to compare it with this one measured by the same script).
"""

from __future__ import annotations

if __name__ == "__main__":
    import argparse
    import math
    import os
    import pathlib
    import sys
    import time

    from playwright.sync_api import sync_playwright

    HERE = pathlib.Path(__file__).resolve().parent
    sys.path.insert(0, str(HERE))
    from st_browser import chromium_path, click_at, click_to_text, launch, serve, wait_idle  # noqa: E402

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=0, help="port for the app (default: a free one)")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long to watch the default config train")
    ap.add_argument("--clicks", type=int, default=8, help="rounds of Train / Pause / Step clicks to time")
    ap.add_argument("--quick", action="store_true", help="skip the cold start and the memory figures")
    ap.add_argument("--app", type=pathlib.Path, default=None, help="the checkout whose app.py to serve")
    args = ap.parse_args()
    TICK = os.sysconf("SC_CLK_TCK")

    def tree(root: int) -> list[int]:
        """`root` and every process below it."""
        out, todo = [], [root]
        while todo:
            pid = todo.pop()
            out.append(pid)
            try:
                todo += [int(k) for k in pathlib.Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
            except OSError:
                pass
        return out

    def cpu_seconds(pids) -> dict[int, float]:
        """User + system CPU seconds of each live process in `pids`."""
        out = {}
        for pid in pids:
            try:
                fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[pid] = (int(fields[11]) + int(fields[12])) / TICK
            except OSError:
                pass
        return out

    def chromium_pids() -> list[int]:
        """This script's Chromium: the chromium processes below this process (not another user's browser)."""
        pids = []
        for pid in tree(os.getpid()):
            try:
                if "chrom" in pathlib.Path(f"/proc/{pid}/comm").read_text():
                    pids.append(pid)
            except OSError:
                pass
        return pids

    def host_busy() -> float:
        """CPU seconds the whole host has been busy (all cores; not idle, not waiting for I/O)."""
        vals = [int(v) for v in pathlib.Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
        return (sum(vals) - vals[3] - vals[4]) / TICK

    class CpuWindow:
        """CPU used between `start()` and `stop()`: by this Chromium, by the server, by this script (and its
        Playwright driver) and by the rest of the host, in cores (CPU seconds per second)."""

        def __init__(self, server_pid: int):
            self.server = server_pid

        def start(self):
            self.t0, self.h0 = time.monotonic(), host_busy()
            self.c0 = cpu_seconds(chromium_pids())
            self.s0 = cpu_seconds(tree(self.server))
            self.m0 = cpu_seconds([p for p in tree(os.getpid()) if p not in self.c0])
            return self

        def stop(self) -> dict[str, float]:
            def delta(before, after):  # processes alive at both ends (a renderer may come and go)
                return sum(after[p] - before[p] for p in after if p in before)

            c1 = cpu_seconds(chromium_pids())
            s1 = cpu_seconds(tree(self.server))
            m1 = cpu_seconds([p for p in tree(os.getpid()) if p not in c1])
            h1, t1 = host_busy(), time.monotonic()
            dt = t1 - self.t0
            chrome, server, mine = delta(self.c0, c1), delta(self.s0, s1), delta(self.m0, m1)
            return {
                "seconds": dt,
                "chromium": chrome,
                "chromium_cores": chrome / dt,
                "server_cores": server / dt,
                "other_cores": max(0.0, (h1 - self.h0) - chrome - server - mine) / dt,
                "host_cores": (h1 - self.h0) / dt,
            }

    FLOOR_HZ, FLOOR_SECONDS = 5, 6.0
    FLOOR_PAGE = (
        "<html><body style='font-family:sans-serif'><h1>floor</h1><p id=n>0</p><script>let n = 0; setInterval(() => "
        f"{{ document.getElementById('n').textContent = (++n).toLocaleString(); }}, {1000 // FLOOR_HZ});</script></body></html>"
    )

    def stats(values) -> str:
        if not values:
            return "no samples"
        v = sorted(values)
        p = lambda q: v[min(len(v) - 1, int(math.ceil(q * len(v))) - 1)]  # noqa: E731
        return f"p50 {p(0.5):.2f} / p95 {p(0.95):.2f} / max {v[-1]:.2f} s (n = {len(v)})"

    def rss_mb(pid: int) -> float:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        return float("nan")

    # records, in the page, every change of the progress number and of the main chart's draws: a MutationObserver
    # sees every DOM update (a timer would miss some when the page's main thread is busy, and a fast one would
    # cost the page more than what it measures)
    RECORDER = """() => {
        if (window.__rec) { window.__rec.obs.disconnect(); }
        const rec = {progress: [], chart: [], lastP: null, lastC: null};
        // the main chart's draws: the live chart counts them on its node (ui/live_chart.js), cheap to read,
        // where reading its lines' paths on every DOM change would cost the page more than the chart does
        const sig = () => { const g = document.querySelector('.st-key-chart_J .mac-lab-live-chart');
                            return g ? g.dataset.redraws || '' : ''; };
        const check = () => {
            const t = performance.now();
            const el = document.querySelector('.st-key-progress .mac-lab-metric-value');
            const p = el ? el.textContent.trim() : null;
            if (p !== rec.lastP) { rec.progress.push([t, p]); rec.lastP = p; }
            const c = sig();
            if (c && c !== rec.lastC) { rec.chart.push([t, c]); rec.lastC = c; }
        };
        // the whole page until the readout and the main chart are there, then those two alone (a chart's redraw
        // changes thousands of nodes, each a record for an observer of the whole page)
        const all = {subtree: true, childList: true, characterData: true, attributes: true,
                     attributeFilter: ['data-redraws']};
        rec.obs = new MutationObserver(() => {
            check();
            const readout = document.querySelector('.st-key-progress .mac-lab-readout');
            const chart = document.querySelector('.st-key-chart_J .mac-lab-live-chart');
            if (readout && chart && !rec.narrow) {
                rec.narrow = true;
                rec.obs.disconnect();
                rec.obs.observe(readout, all);
                rec.obs.observe(chart, {attributes: true, attributeFilter: ['data-redraws']});
            }
        });
        rec.obs.observe(document.body, all);
        rec.t0 = performance.now();
        window.__rec = rec;
    }"""
    READ = """() => ({now: performance.now(), progress: window.__rec.progress, chart: window.__rec.chart,
                      t0: window.__rec.t0})"""
    PROGRESS_LABEL = ".st-key-progress .mac-lab-progress"

    def as_int(text):
        text = (text or "").replace(",", "").strip()
        return int(text) if text.isdigit() else None

    def samples_text(page) -> str:
        return page.evaluate(
            """() => { const e = document.querySelector('.st-key-progress .mac-lab-metric-value');
                       return e ? e.textContent.trim() : ''; }"""
        )

    def button(page, key):
        return page.locator(f".st-key-{key} button").first

    if chromium_path() is None:
        sys.exit("chromium is not on PATH (apt-get install -y chromium)")
    out: list[tuple[str, str]] = []

    def report(name: str, value: str) -> None:
        out.append((name, value))
        print(f"{name:<58} {value}", flush=True)

    with sync_playwright() as pw:
        browser = launch(pw)
        contexts = []

        def new_page():
            ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, device_scale_factor=1)
            contexts.append(ctx)
            pg = ctx.new_page()
            pg.set_default_timeout(120_000)
            return pg

        page = new_page()
        page.goto("about:blank")
        # the machine's floor: a plain page (no Streamlit) whose text changes FLOOR_HZ times a second, as often as
        # the Train page's readout; headless Chromium renders in software, so every new frame costs CPU here
        page.set_content(FLOOR_PAGE)
        time.sleep(1.0)
        floor = CpuWindow(os.getpid()).start()
        time.sleep(FLOOR_SECONDS)
        floor_cores = floor.stop()["chromium_cores"]
        page.goto("about:blank")
        t_start = time.monotonic()
        with serve(log_name="measure-streamlit.log", warm=False, port=args.port or None, root=args.app) as (url, proc):
            try:
                t_health = time.monotonic()
                rss0 = rss_mb(proc.pid)
                page.goto(url)
                page.locator("h1", has_text="MAC Lab").wait_for()
                t_first = time.monotonic()
                if not args.quick:
                    report("cold start: server start -> /_stcore/health", f"{t_health - t_start:.2f} s")
                    report("cold start: server start -> first rendered page (Home h1)", f"{t_first - t_start:.2f} s")
                wait_idle(page)
                rss_home = rss_mb(proc.pid)

                # the Train page: by the sidebar, then loaded directly in a new session
                t0 = time.monotonic()
                page.locator('[data-testid="stSidebarNav"] a', has_text="Train & compare").first.click()
                button(page, "train_start").wait_for()
                page.locator('[data-testid="stAlertContentInfo"]', has_text="Press Train").wait_for()
                t_train_page = time.monotonic() - t0
                wait_idle(page)
                if not args.quick:
                    report("Train page first render (sidebar click -> Train button)", f"{t_train_page:.2f} s")
                    probe = new_page()
                    t0 = time.monotonic()
                    probe.goto(url + "/train")
                    button(probe, "train_start").wait_for()
                    probe.locator('[data-testid="stAlertContentInfo"]', has_text="Press Train").wait_for()
                    report("Train page first render (direct load of /train)", f"{time.monotonic() - t0:.2f} s")
                    probe.context.close()
                    contexts.remove(probe.context)

                # train the default config and watch, on a budget that outlasts the watch (the default one takes a
                # few seconds: its end would fall in the window and leave the readout still)
                page.goto(url + "/train?budget=200000000")
                button(page, "train_start").wait_for()
                wait_idle(page)
                page.evaluate(RECORDER)
                t_click = click_at(page, ".st-key-train_start button")
                page.locator(PROGRESS_LABEL).wait_for()
                first_number = page.evaluate(READ)["progress"]
                t_seen = next((t for t, p in first_number if as_int(p) is not None), None)
                page.wait_for_function(
                    """() => { const e = document.querySelector('.st-key-progress .mac-lab-metric-value');
                               return e && +e.textContent.replace(/,/g, '') > 0; }""",
                    timeout=120_000,
                )
                t_moving = page.evaluate("() => performance.now()")
                report("Train click -> progress shown", f"{(t_seen - t_click) / 1000:.2f} s")
                report("Train click -> first samples counted", f"{(t_moving - t_click) / 1000:.2f} s")
                # watch for args.seconds (or until the training finishes), the CPU from 2 s after the first samples
                # (the charts' first draws are a click's cost, below)
                time.sleep(2.0)
                cpu = CpuWindow(proc.pid).start()
                deadline = time.monotonic() + args.seconds
                rss_train = []
                finished = False
                while time.monotonic() < deadline:
                    time.sleep(0.5)
                    rss_train.append(rss_mb(proc.pid))
                    if "finished" in page.locator(PROGRESS_LABEL).inner_text():
                        finished = True
                        break
                used = cpu.stop()
                rec = page.evaluate(READ)
                prog = [(t, as_int(p)) for t, p in rec["progress"] if t >= t_moving and as_int(p) is not None]
                chart = [t for t, _ in rec["chart"] if t >= t_moving]
                window = (rec["now"] - t_moving) / 1000
                report("watched (s)" + (" — the training finished first" if finished else ""), f"{window:.1f} s")
                report("main chart redraws per second", f"{max(0, len(chart) - 1) / window:.2f} /s")
                report("progress number changes per second", f"{max(0, len(prog) - 1) / window:.2f} /s")
                # the longest the number stood still, from 2 s after it first moved to the end of the watch
                times = [t_moving + 2000] + [t for t, _ in prog if t > t_moving + 2000] + [rec["now"]]
                frozen = max(b - a for a, b in zip(times, times[1:], strict=False)) / 1000
                report("progress number: longest frozen, after the first 2 s", f"{frozen:.2f} s")
                report("Chromium CPU while training (this page's browser)", f"{used['chromium_cores']:.2f} cores")
                report(
                    f"  the floor: a plain page whose text changes {FLOOR_HZ} times a second",
                    f"{floor_cores:.3f} cores (the Train page: {used['chromium_cores'] / max(floor_cores, 1e-3):.0f}×)",
                )
                report("server CPU while training", f"{used['server_cores']:.2f} cores")
                report(
                    "the rest of the host meanwhile (other processes)",
                    f"{used['other_cores']:.2f} cores (host busy {used['host_cores']:.2f} of {os.cpu_count()})",
                )
                if len(prog) >= 2:
                    (ta, na), (tb, nb) = prog[0], prog[-1]
                    report(
                        "training samples/s in total (10 runs, from the number)",
                        f"{(nb - na) / ((tb - ta) / 1000):,.0f}",
                    )
                if not args.quick:
                    report("server RSS before any session", f"{rss0:.0f} MB")
                    report("server RSS with one session on Home (idle)", f"{rss_home:.0f} MB")
                    report("server RSS with one session training (max while watching)", f"{max(rss_train):.0f} MB")

                # clicks, on a training that is surely still running: a budget 50× the default
                page.evaluate("() => window.__rec.obs.disconnect()")
                page.goto(url + "/train?budget=200000000")
                button(page, "train_start").wait_for()
                wait_idle(page)
                now = "() => performance.now()"
                train_fx, pause_fx, rerun_cpu, rerun_wall, pause_cpu = [], [], [], [], []
                for _ in range(args.clicks):
                    # click to effect on the page's own clock: the readout says so
                    train_fx.append(click_to_text(page, ".st-key-train_start button", PROGRESS_LABEL, "running"))
                    time.sleep(2.0)
                    cpu = CpuWindow(proc.pid).start()
                    pause_fx.append(click_to_text(page, ".st-key-train_pause button", PROGRESS_LABEL, "paused"))
                    wait_idle(page, settle=0.5)
                    pause_cpu.append(cpu.stop()["chromium"])
                    # a click that reruns the whole page, the training paused: the browser's CPU for it
                    before = samples_text(page)
                    cpu = CpuWindow(proc.pid).start()
                    t0 = click_at(page, ".st-key-train_step button")
                    page.wait_for_function(
                        """(b) => { const e = document.querySelector('.st-key-progress .mac-lab-metric-value');
                                   return e && e.textContent.trim() !== b; }""",
                        arg=before,
                        timeout=60_000,
                    )
                    wait_idle(page, settle=0.3)
                    used = cpu.stop()
                    rerun_cpu.append(used["chromium"])
                    rerun_wall.append((page.evaluate(now) - t0) / 1000)
                report("Train click -> 'running' shown", stats(train_fx))
                report("Pause click -> 'paused' shown", stats(pause_fx))
                report("Pause click: browser CPU (click -> page idle 0.5 s later)", stats(pause_cpu))
                report("Step click (paused; draws the Step box): browser CPU", stats(rerun_cpu))
                report("  (its wall time, click -> page idle 0.3 s later)", stats(rerun_wall))
                if args.quick:
                    raise SystemExit(0)

                # Pause latency, on a training that is surely still running: a budget 50× the default
                page.evaluate("() => window.__rec.obs.disconnect()")
                page.goto(url + "/train?budget=200000000")
                button(page, "train_start").wait_for()
                wait_idle(page)
                button(page, "train_start").click()
                page.wait_for_function(
                    """() => { const e = document.querySelector('.st-key-progress .mac-lab-metric-value');
                               return e && +e.textContent.replace(/,/g, '') > 0; }""",
                    timeout=120_000,
                )
                time.sleep(3)
                page.evaluate(RECORDER)
                time.sleep(0.5)
                t_pause = click_at(page, ".st-key-train_pause button")
                page.locator(PROGRESS_LABEL, has_text="paused").wait_for(timeout=60_000)
                t_label = page.evaluate("() => performance.now()")
                time.sleep(3)  # the number must then stay put
                rec = page.evaluate(READ)
                changes = [t for t, p in rec["progress"] if t >= t_pause]
                last_change = max(changes) if changes else t_pause
                quiet = (rec["now"] - last_change) / 1000
                report("Pause latency: click -> last change of the number", f"{(last_change - t_pause) / 1000:.2f} s")
                report("Pause latency: click -> 'paused' shown", f"{(t_label - t_pause) / 1000:.2f} s")
                report("  (the number then stayed unchanged for)", f"{quiet:.1f} s")
                wait_idle(page)
                rss_paused = rss_mb(proc.pid)

                # three sessions: this one (paused, keeping its runs) and two more on the Train page
                others = [new_page() for _ in range(2)]
                for pg in others:
                    pg.goto(url + "/train")
                    button(pg, "train_start").wait_for()
                    wait_idle(pg)
                time.sleep(1)
                rss3_open = rss_mb(proc.pid)
                for pg in [page, *others]:
                    button(pg, "train_start").click()
                time.sleep(6)
                rss3_train = rss_mb(proc.pid)
                report("server RSS, 1 session paused (runs kept)", f"{rss_paused:.0f} MB")
                report("server RSS, 3 sessions open (1 with runs, 2 idle)", f"{rss3_open:.0f} MB")
                report("server RSS, 3 sessions training", f"{rss3_train:.0f} MB")
                report(
                    "memory per session (3 training − 1 training) / 2",
                    f"{(rss3_train - max(rss_train)) / 2:.0f} MB",
                )
                for pg in [page, *others]:
                    button(pg, "train_reset").click()
                for pg in [page, *others]:
                    wait_idle(pg)
            finally:
                for ctx in contexts:
                    ctx.close()
                browser.close()
