"""Benchmarks that print figures (docs/design.md §6: commands, not timed assertions). `python -m mac_core bench`.

- samples/s of the readable learner (`learners.run`) and the compiled kernel (`kernels.run_fast`) on
  paper-10x10, T_max 16, tabular, constant-step SGD, MAC and vanilla (wall and CPU time);
- samples/s of the compiled learner with the authors' networks (`network_kernel.run_fast`, features "mlp")
  on paper-10x10, T_max 16, MAC and vanilla, SGD and AdaGrad (`--networks-only`: this figure alone);
- `train()`: one run of 10M samples with the exact metrics recorded, best of 3;
- the Trainer: 2 methods × 5 seeds on 1 and 2 threads;
- numba: first compile in a fresh cache directory (a subprocess with NUMBA_CACHE_DIR), then start-up with
  that cache;
- one recorded metrics point (J, ‖∇J‖, critic error: `recorder.Recorder`, sparse) on open grids of 100, 400,
  900 and 3,600 states against two dense solves, the fitted growth exponents, τ_mix's own cost, and how fast
  a Python thread runs while records run in another (the GIL);
- exact diagnostics on a 30×30 open grid: J and ∇J (`exact.diagnose`), τ_mix (`exact.mixing_time`), J*.

`--markdown [PATH]` also writes the figures, each with the command that measures it and the machine, to
PATH (default docs/benchmarks.md); `--classroom` adds a class on one server (`tests/load/harness.py`, from
a checkout with Chromium and Playwright).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

_WARMUP = (
    "import time; t0 = time.perf_counter(); import mac_core.learning.trainer as t; t1 = time.perf_counter(); "
    "t.warmup(); t2 = time.perf_counter(); print(t1 - t0, t2 - t1)"
)
ROOT = pathlib.Path(__file__).resolve().parents[1]
HARNESS = ROOT / "tests" / "load" / "harness.py"
SERVER_SECONDS = 30.0
"""How long `--classroom` watches each class of protocol-level students train."""


def _time_reference(mdp, cfg, phi, samples):
    from mac_core.learning import learners as L
    from mac_core.learning.learner_state import init_state

    st = init_state(mdp, cfg, phi)
    t0 = time.perf_counter()
    L.run(mdp, cfg, phi, st, samples, 10**12)
    return st.samples / (time.perf_counter() - t0)


def _time_fast(mdp, cfg, phi, samples, rounds=3):
    """(samples per wall second, per CPU second) of the kernel alone (uniforms drawn inline), best of
    `rounds` runs from a fresh state."""
    from mac_core.learning import kernels as K
    from mac_core.learning.learner_state import init_state

    work = K.workspace(mdp, cfg, phi)
    K.run_fast(mdp, cfg, phi, init_state(mdp, cfg, phi), 100, 10**12, work)  # compiled / loaded
    wall, cpu = 0.0, 0.0
    for _ in range(rounds):
        st = init_state(mdp, cfg, phi)
        w0, c0 = time.perf_counter(), time.thread_time()
        K.run_fast(mdp, cfg, phi, st, samples, 10**12, work)
        wall = max(wall, st.samples / (time.perf_counter() - w0))
        cpu = max(cpu, st.samples / (time.thread_time() - c0))
    return wall, cpu


def time_train(budget: int = 10_000_000, rounds: int = 3) -> dict:
    """{method: (samples per wall second, per CPU second)} of `train()`, best of `rounds`: paper-10x10,
    T_max 16, constant-step SGD, one seed, the exact metrics recorded 500 times (τ_mix 40 times)."""
    from mac_core.learning.config import TrainConfig
    from mac_core.learning.trainer import train

    res = {}
    for method in ("mac", "vanilla"):
        fields = dict(map="paper-10x10", method=method, t_max=16, seeds=(0,), budget=budget)
        train(TrainConfig(**{**fields, "budget": 1_000}))  # compiled / loaded outside the timing
        wall, cpu = 0.0, 0.0
        for _ in range(rounds):
            w0, c0 = time.perf_counter(), time.thread_time()
            r = train(TrainConfig(**fields))
            w, c = time.perf_counter() - w0, time.thread_time() - c0
            n = int(r.table()["samples"].max())
            wall, cpu = max(wall, n / w), max(cpu, n / c)
        res[method] = (wall, cpu)
    return res


def _compile_times():
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        for _ in range(2):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", _WARMUP], env=env, capture_output=True, text=True, check=True)
            wall = time.perf_counter() - t0
            imp, warm = (float(x) for x in res.stdout.split())
            out.append((wall, imp, warm))
    return out


def _best_of(fn, k=3):
    best = float("inf")
    for _ in range(k):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def time_networks(samples: int = 500_000, rounds: int = 3, out=print) -> dict:
    """{"mac/sgd": (samples per wall second, per CPU second), ...}: the compiled learner with the authors'
    networks (features "mlp") on paper-10x10, T_max 16, best of `rounds` runs of `samples` from fresh
    networks."""
    from mac_core.learning import network_kernel as NK
    from mac_core.learning.config import LearnerConfig
    from mac_core.learning.learner_state import init_state
    from mac_core.model.features import features
    from mac_core.model.grid import PRESETS
    from mac_core.model.mdp import TabularMDP

    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    X = features(mdp, "mlp")
    res = {}
    out("  the authors' networks (features mlp: two ReLU layers of 64), paper-10x10, T_max 16, best of 3:")
    for method in ("mac", "vanilla"):
        for optimizer in ("sgd", "adagrad"):
            cfg = LearnerConfig.paper("paper-10x10", method=method, features="mlp", optimizer=optimizer)
            work = NK.workspace(mdp, cfg, X)
            NK.run_fast(mdp, cfg, X, init_state(mdp, cfg, X), 100, 10**12, work)  # compiled / loaded
            wall, cpu = 0.0, 0.0
            for k in range(rounds):
                st = init_state(mdp, cfg, X, net_seed=k)
                w0, c0 = time.perf_counter(), time.thread_time()
                NK.run_fast(mdp, cfg, X, st, samples, 10**12, work)
                wall = max(wall, st.samples / (time.perf_counter() - w0))
                cpu = max(cpu, st.samples / (time.thread_time() - c0))
            res[f"{method}/{optimizer}"] = (wall, cpu)
            out(
                f"    {method:8s} {optimizer:8s} {cpu / 1e3:8.1f} k samples/s CPU ({wall / 1e3:.1f} k wall, "
                f"{1e6 / cpu:.2f} µs a sample)"
            )
    return res


def run(
    samples: int = 5_000_000,
    reference_samples: int = 100_000,
    compile_: bool = True,
    train_budget: int = 10_000_000,
    out=print,
) -> dict:
    """Run the benchmarks, print a table, and return the figures as a dict."""
    from mac_core.learning.config import LearnerConfig
    from mac_core.model.features import features
    from mac_core.model.grid import PRESETS, empty_grid
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import exact

    res = {}
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    phi = features(mdp, "tabular")
    out(f"MAC Lab bench — paper-10x10, T_max 16, tabular, constant SGD; {machine()}")
    if compile_:
        (w1, i1, c1), (w2, i2, c2) = _compile_times()
        res.update(compile_s=c1, cached_startup_s=c2, import_s=i2)
        out(f"  numba first compile (fresh cache)   {c1:7.2f} s   (subprocess wall {w1:.2f} s)")
        out(
            f"  start-up with the cache             {c2:7.2f} s   (import mac_core.learning.trainer {i2:.2f} s, wall {w2:.2f} s)"
        )
    for method in ("mac", "vanilla"):
        cfg = LearnerConfig.paper("paper-10x10", method=method)
        ref = _time_reference(mdp, cfg, phi, reference_samples)
        wall, cpu = _time_fast(mdp, cfg, phi, samples)
        res[method] = dict(reference=ref, fast_wall=wall, fast_cpu=cpu)
        out(
            f"  {method:8s} readable {ref / 1e3:7.1f} k samples/s | kernel {wall / 1e6:6.2f} M samples/s wall, "
            f"{cpu / 1e6:6.2f} M/s CPU ({1e9 / cpu:5.1f} ns/sample) | speed-up ×{wall / ref:,.0f}"
        )
    res["networks"] = time_networks(out=out)
    res["train"] = time_train(train_budget)
    res["train_budget"] = train_budget
    for method, (wall, cpu) in res["train"].items():
        out(
            f"  train(), {method:8s} 1 seed × {train_budget / 1e6:g}M samples, 500 records: "
            f"{cpu / 1e6:5.2f} M samples/s CPU ({wall / 1e6:5.2f} wall), best of 3"
        )
    res.update(_time_trainer(out))
    res.update(time_records(out))
    big = TabularMDP.from_grid(empty_grid(30))
    theta = np.zeros((big.n_states, big.n_actions))
    pi = exact.softmax(theta)
    t_diag = _best_of(lambda: exact.diagnose(big, theta))
    tau = [None]
    t_mix = _best_of(lambda: tau.__setitem__(0, exact.mixing_time(big, pi)))
    res.update(diagnose_30x30_s=t_diag, mixing_30x30_s=t_mix, tau_30x30=tau[0])
    out(f"  exact on 30×30 open grid (S = {big.n_states}), uniform policy, best of 3:")
    out(f"    J, ∇J (diagnose)  {t_diag * 1e3:8.1f} ms")
    out(f"    τ_mix(1/4) = {tau[0]}  {t_mix * 1e3:8.1f} ms")
    J_s = _best_of(lambda: exact.average_reward(big, pi))
    g_s = _best_of(lambda: exact.policy_gradient(big, theta))
    star_s = _best_of(lambda: exact.optimal_average_reward(big))
    res.update(J_30x30_s=J_s, grad_30x30_s=g_s, jstar_30x30_s=star_s)
    out(f"    J alone {J_s * 1e3:.1f} ms, ∇J alone {g_s * 1e3:.1f} ms, J* (RVI) {star_s * 1e3:.1f} ms")
    return res


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else what `platform` says, else "unknown CPU"."""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name") and ":" in line:
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> str:
    """The machine the figures are measured on: cores, CPU model, OS, Python."""
    return (
        f"{os.cpu_count()} core(s), {cpu_model()}; {platform.system()} {platform.machine()}, "
        f"Python {platform.python_version()}"
    )


def classroom(
    sessions: tuple[int, ...] = (1,), seconds: float = 20.0, out=print, protocol: bool = False
) -> tuple[dict, dict]:
    """({K: the load harness's figures}, {K: why it failed}) for K sessions training at once against one app
    server (`tests/load/harness.py --json`, each K in its own process): Chromium pages, or with `protocol`
    students that speak Streamlit's websocket protocol (so the server is what is measured). Needs a checkout
    with Chromium and Playwright (else RuntimeError)."""
    if not HARNESS.is_file():
        raise RuntimeError(f"--classroom needs a checkout of MAC Lab ({HARNESS.relative_to(ROOT)} is not there)")
    res, failed = {}, {}
    for k in sessions:
        cmd = [sys.executable, str(HARNESS), "--sessions", str(k), "--seconds", f"{seconds:g}", "--json"]
        cmd += ["--protocol"] if protocol else []
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
            failed[k] = tail[0]
            out(f"  class of {k}: the load harness failed: {tail[0]}")
            continue
        try:
            res[k] = r = json.loads((done.stdout.strip().splitlines() or [""])[-1])
        except ValueError:
            failed[k] = "the load harness printed no figures"
            out(f"  class of {k}: the load harness printed no figures")
            continue
        if protocol:
            out(
                f"  {k} protocol students: Train p95 {_p(r['train_effect'], 0.95):.1f} s, Pause p95 "
                f"{_p(r['pause_effect'], 0.95):.1f} s, readout gap p95 {_p(r['gap'], 0.95):.1f} s, RSS "
                f"{r['rss_train_mb']:.0f} MB"
            )
            continue
        out(
            f"  class of {k}: Train p50 {_p(r['train_effect'], 0.5):.1f} s, Pause p50 {_p(r['pause_effect'], 0.5):.1f}"
            f" s, server {r['cpu_server']:.2f} cores, Chromium {r['cpu_browser']:.2f}, RSS {r['rss_train_mb']:.0f} MB"
        )
    return res, failed


def _p(values, q: float) -> float:
    """The nearest-rank percentile q of `values` (the load harness's rule)."""
    v = sorted(values)
    return v[max(0, min(len(v) - 1, int(np.ceil(q * len(v))) - 1))]


def markdown(
    res: dict,
    command: str,
    classroom_res: dict | None = None,
    classroom_seconds: float = 20.0,
    server_res: dict | None = None,
    measured_by: str = "python -m mac_core bench",
    server_seconds: float = 30.0,
) -> str:
    """docs/benchmarks.md: every figure of `res` (from `run`) with the command that measures it (`measured_by`;
    the class's, the load harness) and the machine; `command` is the one that writes the file."""
    ms = lambda s: f"{s * 1e3:.2f} ms" if s < 0.01 else f"{s * 1e3:.0f} ms" if s < 1 else f"{s:.2f} s"  # noqa: E731
    lines = [
        "# MAC Lab — benchmarks",
        "",
        f"Written by `{command}`; rerun it to measure your machine. Compare figures as ratios of one run:",
        "absolute figures depend on the machine and on what else runs on it.",
        "",
        f"**Machine:** {machine()}.",
        "",
        "## The learners",
        "",
        "paper-10x10, T_max 16, tabular features, constant-step SGD; CPU time of the thread that runs it.",
        "",
        "| what | MAC | vanilla | measured by |",
        "|---|---|---|---|",
    ]
    cmd = f"`{measured_by}`"
    r = {m: res[m] for m in ("mac", "vanilla")}
    lines.append(
        f"| readable learner (`learners.run`), samples/s | {r['mac']['reference'] / 1e3:,.1f} k | "
        f"{r['vanilla']['reference'] / 1e3:,.1f} k | {cmd} |"
    )
    lines.append(
        "| compiled kernel (`kernels.run_fast`), samples/s of CPU time | "
        + " | ".join(f"{r[m]['fast_cpu'] / 1e6:.1f} M ({1e9 / r[m]['fast_cpu']:.0f} ns a sample)" for m in r)
        + f" | {cmd} |"
    )
    lines.append(
        f"| `train()`, one seed × {res['train_budget'] / 1e6:g}M samples, the exact metrics recorded 500 times "
        "(τ_mix 40), samples/s of CPU time | "
        + " | ".join(f"{res['train'][m][1] / 1e6:.1f} M" for m in ("mac", "vanilla"))
        + f" | {cmd} |"
    )
    if "networks" in res:
        for opt in ("sgd", "adagrad"):
            lines.append(
                f"| compiled learner with the authors' networks (`network_kernel.run_fast`, features mlp), {opt}, "
                "samples/s of CPU time | "
                + " | ".join(f"{res['networks'][f'{m}/{opt}'][1] / 1e3:,.0f} k" for m in ("mac", "vanilla"))
                + f" | {cmd} |"
            )
    lines += [
        "",
        "| what | figure | measured by |",
        "|---|---|---|",
    ]
    for t in (1, 2):
        lines.append(
            f"| Trainer, 2 methods × 5 seeds × 2M samples on paper-10x10, 500 records a run, {t} thread{'s' if t > 1 else ''} | "
            f"{res[f'trainer_{t}_threads'] / 1e6:.1f} M samples/s in total | {cmd} |"
        )
    if "compile_s" in res:
        lines.append(f"| numba: first compile of the kernels (fresh cache) | {res['compile_s']:.1f} s | {cmd} |")
        lines.append(f"| numba: start-up with the cache | {res['cached_startup_s']:.2f} s | {cmd} |")
    lines += [
        "",
        "## The exact metrics",
        "",
        "One recorded point (J, ‖∇J‖, critic error) for a random softmax policy on open grids, tabular features,",
        "best of 5: the sparse recorder (`truth/recorder.py`) against two dense solves; τ_mix's own cost where",
        f"it is recorded. All measured by {cmd}.",
        "",
        "| states | sparse record | dense solves | τ_mix |",
        "|---|---|---|---|",
    ]
    for S in res["record_states"]:
        dense = res.get(f"dense_record_{S}_s")
        tau = res.get(f"tau_{S}_s")
        lines.append(
            f"| {S:,} | {ms(res[f'record_{S}_s'])} | {ms(dense) if dense else 'not run'} | "
            f"{ms(tau) if tau is not None else 'not computed'} |"
        )
    lines += [
        "",
        f"Growth: the sparse record ~ S^{res['record_growth']:.2f}, the dense solves ~ "
        f"S^{res['dense_record_growth']:.2f}. A Python thread runs at {res['python_rate_beside_records']:.0%} "
        "of its speed alone beside a thread recording the largest grid (the records release the GIL).",
        "",
        f"Exact diagnostics on a 30×30 open grid (900 states), uniform policy, best of 3 ({cmd}): J "
        f"{ms(res['J_30x30_s'])}, ∇J {ms(res['grad_30x30_s'])}, J and ∇J together (`exact.diagnose`) "
        f"{ms(res['diagnose_30x30_s'])}, τ_mix {ms(res['mixing_30x30_s'])} (τ_mix = {res['tau_30x30']}), "
        f"J* {ms(res['jstar_30x30_s'])}.",
    ]
    if classroom_res:
        lines += _classroom_markdown(classroom_res, classroom_seconds)
    if server_res:
        lines += _server_markdown(server_res, server_seconds)
    return "\n".join(lines) + "\n"


def _server_markdown(res: dict, seconds: float) -> list[str]:
    """What one server holds: K protocol-level students (tests/load/protocol.py) training at once."""
    lines = [
        "",
        "## What one server holds",
        "",
        "K students that speak Streamlit's websocket protocol (as the page's frontend does, so their browsers",
        "cost this machine nothing) train paper-10x10 with both methods × 5 seeds at once against one app server,",
        f"watched for {seconds:g} s. Click-to-effect: click sent → first message (or live-feed answer) that shows the effect; p50 / p95",
        "over students (nearest rank). Other processes' CPU is what the rest of the host took meanwhile.",
        "",
        "| K | Train click-to-effect | Pause click-to-effect | longest readout gap p95 | slowest student "
        "| server RSS | server CPU | other processes | workers left | errors / closed | measured by |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, r in sorted(res.items(), key=lambda kv: int(kv[0])):
        q = lambda name, r=r: f"{_p(r[name], 0.5):.1f} / {_p(r[name], 0.95):.1f} s"  # noqa: E731
        rates = r["samples_per_s"]
        mean = sum(rates) / len(rates) if rates else 0.0
        slowest = min(rates) / mean if mean else 0.0
        cpu = r["cpu_training"]
        lines.append(
            f"| {k} | {q('train_effect')} | {q('pause_effect')} | {_p(r['gap'], 0.95):.1f} s | {slowest:.2f} of the "
            f"mean | {r['rss_train_mb']:.0f} MB | {cpu['server']:.2f} cores | {cpu['others']:.2f} cores | "
            f"{r['workers_after']} | {len(r['errors'])} / {len(r['closed'])} | "
            f"`python tests/load/harness.py --protocol --sessions {k} --seconds {seconds:g}` |"
        )
    return lines


def _classroom_markdown(res: dict, seconds: float) -> list[str]:
    lines = [
        "",
        "## A class on one server",
        "",
        "K browser sessions (one headless Chromium on the same machine) train paper-10x10 with both methods × 5",
        f"seeds at once against one app server, watched for {seconds:g} s; times from each page's own clock",
        "(p50 / p95 over sessions, nearest rank). In a class each page's browser cost falls on its student's",
        "machine; here every page's browser shares the server's cores.",
        "",
        "| K | Train click-to-effect | Pause click-to-effect | longest frozen readout | samples/s in total "
        "| server RSS idle → training | server CPU | Chromium CPU | measured by |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, r in sorted(res.items(), key=lambda kv: int(kv[0])):
        q = lambda name, r=r: f"{_p(r[name], 0.5):.1f} / {_p(r[name], 0.95):.1f} s"  # noqa: E731
        lines.append(
            f"| {k} | {q('train_effect')} | {q('pause_effect')} | {q('freeze')} | {r['samples_per_s'] / 1e6:.2f} M | "
            f"{r['rss_idle_mb']:.0f} → {r['rss_train_mb']:.0f} MB | {r['cpu_server']:.2f} cores | "
            f"{r['cpu_browser']:.2f} cores | `python tests/load/harness.py --sessions {k} --seconds {seconds:g}` |"
        )
    by_k = {int(k): r for k, r in res.items()}
    if 1 in by_k:
        lines += [
            "",
            f"What a student's machine spends: one training page keeps its browser at {by_k[1]['cpu_browser']:.2f} "
            "cores (K = 1).",
        ]
    big = max(by_k)
    if big > 1:
        r = by_k[big]
        per = (r["rss_train_mb"] - r["rss_idle_mb"]) / big
        lines += [
            "",
            f"What the server holds: {big} trainings at once in {r['rss_train_mb']:.0f} MB ({per:.0f} MB a training "
            f"above idle), {r['samples_per_s'] / 1e6:.2f} M samples/s in total, its own CPU {r['cpu_server']:.2f} "
            f"cores (K = {big}).",
        ]
    return lines


def _time_trainer(out) -> dict:
    """The whole Trainer (kernel + exact metrics recorded 500 times per run) on the paper's fig1b setting."""
    from mac_core.learning.config import TrainConfig
    from mac_core.learning.trainer import Trainer

    cfg = TrainConfig(map="paper-10x10", budget=2_000_000)
    Trainer(cfg.replace(budget=1_000, seeds=(0,))).advance(1_000)  # compile outside the timing
    out_ = {}
    for threads in (1, 2):
        tr = Trainer(cfg)
        t0 = time.perf_counter()
        tr.advance(cfg.budget, workers=threads)
        rate = tr.samples() / (time.perf_counter() - t0)
        out_[f"trainer_{threads}_threads"] = rate
        out(
            f"  Trainer, 2 methods × 5 seeds × 2M samples, 500 records/run, {threads} thread(s): "
            f"{rate / 1e6:5.2f} M samples/s in total"
        )
    return out_


def _dense_solves(mdp, theta) -> None:
    """d and V of the softmax policy θ by two dense solves of S×S systems (what a record would cost without
    the sparse LU): (I − P_πᵀ) d = 0 with Σd = 1, then (I − P_π + 1dᵀ) V = r_π − J."""
    from mac_core.truth import exact

    P, r = exact.policy_chain(mdp, exact.softmax(theta))
    n = len(r)
    M = np.eye(n) - P.T
    M[-1, :] = 1.0
    rhs = np.zeros(n)
    rhs[-1] = 1.0
    d = np.linalg.solve(M, rhs)
    np.linalg.solve(np.eye(n) - P + d[None, :], r - d @ r)


def time_records(out=print, sides=(10, 20, 30, 60), dense_up_to=900) -> dict:
    """Cost of one record (J, ‖∇J‖, critic error) by the sparse recorder and by two dense solves, on open
    grids, for a random softmax policy and tabular features; growth exponents fitted by least squares on
    log cost against log S; τ_mix's cost where it is recorded; how fast a Python thread runs beside records."""
    import math

    from mac_core.model.features import features
    from mac_core.model.grid import empty_grid
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import recorder as metrics

    rng = np.random.default_rng(0)
    metrics.Recorder(TabularMDP.from_grid(empty_grid(2)), np.eye(3))(np.zeros((3, 5)), np.zeros(3), False, 0)
    sizes, sparse_s, dense_sizes, dense_s, res = [], [], [], [], {}
    out("  one recorded point (J, ‖∇J‖, critic error), random policy, tabular features, best of 5:")
    for n in sides:
        mdp = TabularMDP.from_grid(empty_grid(n))
        phi = features(mdp, "tabular")
        theta = rng.normal(size=(mdp.n_states, mdp.n_actions))
        omega = rng.normal(size=mdp.n_states)
        t0 = time.perf_counter()
        rec = metrics.Recorder(mdp, phi)
        setup = time.perf_counter() - t0
        rec(theta, omega, False, 0)  # compiled / loaded
        t_new = _best_of(lambda rec=rec, th=theta, om=omega: rec(th, om, False, 0), 5)
        S = int(mdp.reachable.sum())
        sizes.append(S)
        sparse_s.append(t_new)
        line = f"    S = {S:5d}: sparse {t_new * 1e3:7.2f} ms (once per MDP: {setup * 1e3:5.1f} ms)"
        if S <= dense_up_to:
            t_old = _best_of(lambda m=mdp, th=theta: _dense_solves(m, th), 3)
            dense_sizes.append(S)
            dense_s.append(t_old)
            res[f"dense_record_{S}_s"] = t_old
            line += f" | dense {t_old * 1e3:8.2f} ms | ×{t_old / t_new:5.1f}"
        else:
            line += " | dense not run (its P[S, A, S'] alone is 518 MB)"
        if S <= metrics.TAU_MAX_STATES:
            t_tau = _best_of(lambda rec=rec, th=theta, om=omega: rec(th, om, True, 10_000), 2) - t_new
            res[f"tau_{S}_s"] = t_tau
            line += f" | τ_mix +{t_tau * 1e3:7.1f} ms"
        else:
            line += f" | τ_mix not computed (> {metrics.TAU_MAX_STATES} states)"
        out(line)
    k_new = float(np.polyfit(np.log(sizes), np.log(sparse_s), 1)[0])
    k_old = float(np.polyfit(np.log(dense_sizes), np.log(dense_s), 1)[0])
    out(
        f"    growth: sparse ~ S^{k_new:.2f} (goal ≤ S^1.5), dense ~ S^{k_old:.2f} (sizes {dense_sizes[0]}..{dense_sizes[-1]})"
    )
    # the GIL: how fast does a pure-Python thread run beside a thread recording the biggest grid, against
    # beside another pure-Python thread (which holds the GIL whenever it runs)?
    alone = _python_rate(None)
    beside_records = _python_rate(lambda: rec(theta, omega, False, 0)) / alone
    beside_python = _python_rate(lambda: sum(range(20_000))) / alone
    out(
        f"    GIL: a Python thread runs at {beside_records:.0%} of its speed alone beside a thread recording "
        f"S = {sizes[-1]} (beside a pure-Python thread: {beside_python:.0%})"
    )
    res.update({f"record_{S}_s": t for S, t in zip(sizes, sparse_s, strict=True)})
    res["record_states"] = sizes
    res.update(record_growth=k_new, dense_record_growth=k_old, python_rate_beside_records=beside_records)
    if not math.isfinite(k_new):
        raise RuntimeError("could not fit the growth exponent")
    return res


def _python_rate(work, seconds: float = 1.0) -> float:
    """Iterations per second of a pure-Python loop in this thread while `work()` repeats in another."""
    import threading

    stop = threading.Event()

    def loop():
        while not stop.is_set():
            work()

    worker = threading.Thread(target=loop, daemon=True) if work else None
    if worker:
        worker.start()
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            count += 1
    rate = count / (time.perf_counter() - t0)
    stop.set()
    if worker:
        worker.join()
    return rate


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m mac_core bench", description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=5_000_000, help="samples per fast run, best of 3 (default 5M)")
    p.add_argument("--reference-samples", type=int, default=100_000, help="samples per reference run (default 100k)")
    p.add_argument("--no-compile", action="store_true", help="skip the numba compile / start-up measurement")
    p.add_argument(
        "--networks-only",
        action="store_true",
        help="measure only the learner with the authors' networks (features mlp): samples/s of one thread",
    )
    p.add_argument("--train-budget", type=int, default=10_000_000, help="samples per train() run (default 10M)")
    p.add_argument(
        "--markdown",
        nargs="?",
        const="docs/benchmarks.md",
        metavar="PATH",
        help="also write the figures as markdown to PATH (default docs/benchmarks.md)",
    )
    p.add_argument(
        "--classroom",
        action="store_true",
        help="also measure one browser page's cost (one Chromium session) and what one app server holds "
        "(classes of protocol-level students; tests/load/harness.py; needs a checkout with Chromium and Playwright)",
    )
    p.add_argument(
        "--classroom-sessions",
        type=int,
        nargs="+",
        default=[10, 30],
        metavar="K",
        help="the classes of protocol-level students --classroom runs (default 10 30)",
    )
    a = p.parse_args(argv)
    if any(k < 1 for k in a.classroom_sessions):
        p.error(f"--classroom-sessions: each K must be at least 1, got {a.classroom_sessions}")
    for name in ("samples", "reference_samples", "train_budget"):
        if getattr(a, name) < 1_000:
            p.error(f"--{name.replace('_', '-')} must be at least 1000, got {getattr(a, name)}")
    if a.markdown is not None:
        target = pathlib.Path(a.markdown)
        if not target.parent.is_dir():
            p.error(f"--markdown: the folder {target.parent} does not exist")
    if a.networks_only:
        print(f"MAC Lab bench — {machine()}")
        time_networks()
        return 0
    res = run(
        samples=a.samples,
        reference_samples=a.reference_samples,
        compile_=not a.no_compile,
        train_budget=a.train_budget,
    )
    room, failed, server = None, {}, None
    if a.classroom:
        try:
            room, failed = classroom((1,))
            server, failed_server = classroom(tuple(a.classroom_sessions), SERVER_SECONDS, protocol=True)
            failed.update({f"{k} protocol students": why for k, why in failed_server.items()})
        except RuntimeError as e:
            print(f"python -m mac_core bench: {e}", file=sys.stderr)
            return 2
    if a.markdown is not None:
        options = "".join(
            f" --{name.replace('_', '-')} {getattr(a, name)}"
            for name, default in (("samples", 5_000_000), ("reference_samples", 100_000), ("train_budget", 10_000_000))
            if getattr(a, name) != default
        ) + (" --no-compile" if a.no_compile else "")
        command = "python -m mac_core bench --markdown" + (" --classroom" if a.classroom else "")
        if a.classroom and a.classroom_sessions != [10, 30]:
            command += " --classroom-sessions " + " ".join(map(str, a.classroom_sessions))
        text = markdown(
            res,
            command + options,
            room,
            server_res=server,
            server_seconds=SERVER_SECONDS,
            measured_by="python -m mac_core bench" + options,
        )
        target.write_text(text, encoding="utf-8")
        print(f"wrote {target}")
    for k, why in failed.items():
        print(f"python -m mac_core bench: the class of {k} was not measured ({why}); run it again", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
