"""Benchmarks that print figures (docs/design.md §6: commands, not timed assertions). `python -m mac_core bench`.

- samples/s of the readable learner (`learners.run`) and the compiled kernel (`kernels.run_fast`) on
  paper-10x10, T_max 16, tabular, constant-step SGD, MAC and vanilla (wall and CPU time: this machine is shared);
- `train()` of today against `train()` of `LEGACY_COMMIT` (the code before issue 9), in this process,
  alternately, best of 3, and against the prototype figures of issue 9;
- numba: first compile in a fresh cache directory (a subprocess with NUMBA_CACHE_DIR), then start-up with
  that cache;
- one recorded metrics point (J, ‖∇J‖, critic error: `metrics.Recorder`, sparse) on open grids of 100, 400,
  900 and 3,600 states against the dense path it replaced, the fitted growth exponents, τ_mix's own cost,
  and how long a Python thread is held up while records run in another (the GIL);
- exact diagnostics on a 30×30 open grid: J and ∇J (`exact.diagnose`), τ_mix (`exact.mixing_time`), best of 3.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

LEGACY_COMMIT = "6fc1f70a44fa7f2245d07ecb684979bd9982a2ff"
"""The code before the kernel rewrite (issue 9): `train()` of this commit is the baseline of the comparison."""
PROTOTYPE = (17.8, 26.9)
"""M samples/s of the prototype kernel (issue 9; loaded and quiet machine), for reference."""

_WARMUP = (
    "import time; t0 = time.perf_counter(); import mac_core.learning.kernels as k; t1 = time.perf_counter(); "
    "k.warmup(); t2 = time.perf_counter(); print(t1 - t0, t2 - t1)"
)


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


def load_legacy(commit: str = LEGACY_COMMIT):
    """`mac_core` as it was at `commit`, importable as the package `mac_core_legacy` (extracted with
    `git archive` into the temp directory once; numba caches its compiled code there). None, with the
    reason printed, if this is not a git checkout."""
    import importlib

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    base = os.path.join(tempfile.gettempdir(), f"mac-lab-legacy-{commit[:12]}")
    pkg = os.path.join(base, "mac_core_legacy")
    if not os.path.isdir(pkg):
        try:
            tar = subprocess.run(
                ["git", "-C", root, "archive", commit, "mac_core"], capture_output=True, check=True
            ).stdout
        except (OSError, subprocess.CalledProcessError) as e:
            print(f"  (no legacy comparison: cannot read commit {commit[:12]} with git: {e})")
            return None
        tmp = tempfile.mkdtemp(dir=tempfile.gettempdir())
        subprocess.run(["tar", "-x", "-C", tmp], input=tar, check=True)
        os.makedirs(base, exist_ok=True)
        os.replace(os.path.join(tmp, "mac_core"), pkg)
    if base not in sys.path:
        sys.path.insert(0, base)
    return importlib.import_module("mac_core_legacy.trainer")


def _time_train(module, config_cls, fields: dict) -> tuple[float, float]:
    """(samples per wall second, samples per CPU second) of `train(config)` of one code version."""
    cfg = config_cls(**fields)
    w0, c0 = time.perf_counter(), time.thread_time()
    res = module.train(cfg)
    wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
    n = int(res.table()["samples"].max())
    return n / wall, n / cpu


def train_comparison(budget: int = 10_000_000, rounds: int = 3, out=print) -> dict:
    """`train()` today against `train()` of `LEGACY_COMMIT`, alternately in this process, best of `rounds`:
    paper-10x10, T_max 16, constant-step SGD, one seed, exact metrics recorded 500 times (τ_mix 40)."""
    from mac_core.learning import trainer as new
    from mac_core.learning.config import TrainConfig
    from mac_core.truth.libm import numba_binding

    legacy = load_legacy()
    res = {}
    if legacy is None:
        return res
    from mac_core_legacy.config import TrainConfig as LegacyConfig

    out(
        f"  train(): paper-10x10, T_max 16, constant SGD, 1 seed × {budget / 1e6:g}M samples, 500 records "
        f"(40 with τ_mix); best of {rounds}, old and new alternately (old = {LEGACY_COMMIT[:7]})"
    )
    for method in ("mac", "vanilla"):
        fields = dict(map="paper-10x10", method=method, t_max=16, seeds=(0,), budget=budget)
        with numba_binding():  # the old code as it ran: its compiled code loads with numba's C math binding
            legacy.train(LegacyConfig(**{**fields, "budget": 1_000}))  # (and compiles outside the timing)
        new.train(TrainConfig(**{**fields, "budget": 1_000}))
        best = {"old": (0.0, 0.0), "new": (0.0, 0.0)}
        for _ in range(rounds):
            for name, mod, cls in (("old", legacy, LegacyConfig), ("new", new, TrainConfig)):
                wall, cpu = _time_train(mod, cls, fields)
                best[name] = (max(best[name][0], wall), max(best[name][1], cpu))
        (ow, oc), (nw, nc) = best["old"], best["new"]
        res[method] = dict(old_wall=ow, old_cpu=oc, new_wall=nw, new_cpu=nc)
        out(
            f"    {method:8s} old {oc / 1e6:5.2f} M/s CPU ({ow / 1e6:5.2f} wall) | new {nc / 1e6:5.2f} M/s CPU "
            f"({nw / 1e6:5.2f} wall) | ×{nc / oc:.2f} CPU, ×{nw / ow:.2f} wall"
        )
    lo, hi = PROTOTYPE
    out(
        f"    prototype kernel (issue 9, other runs): {lo}-{hi} M samples/s; new MAC train() "
        f"= {res['mac']['new_cpu'] / 1e6 / hi:.2f}-{res['mac']['new_cpu'] / 1e6 / lo:.2f}× of it (CPU time)"
    )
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
    out(f"MAC Lab bench — paper-10x10, T_max 16, tabular, constant SGD; {os.cpu_count()} CPU(s)")
    if compile_:
        (w1, i1, c1), (w2, i2, c2) = _compile_times()
        res.update(compile_s=c1, cached_startup_s=c2, import_s=i2)
        out(f"  numba first compile (fresh cache)   {c1:7.2f} s   (subprocess wall {w1:.2f} s)")
        out(
            f"  start-up with the cache             {c2:7.2f} s   (import mac_core.learning.kernels {i2:.2f} s, wall {w2:.2f} s)"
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
    res["train"] = train_comparison(train_budget, out=out)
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


def time_records(out=print, sides=(10, 20, 30, 60), dense_up_to=900) -> dict:
    """Cost of one record (J, ‖∇J‖, critic error) by the sparse recorder and by the old dense one, on open
    grids, for a random softmax policy and tabular features; growth exponents fitted by least squares on
    log cost against log S; τ_mix's cost where it is recorded; the longest stall of a Python thread."""
    import math

    from mac_core.model.features import features
    from mac_core.model.grid import empty_grid
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import recorder as metrics

    rng = np.random.default_rng(0)
    metrics.Recorder(TabularMDP.from_grid(empty_grid(2)), np.eye(3))(np.zeros((3, 5)), np.zeros(3), False, 0)
    sizes, sparse_s, dense_sizes, dense_s = [], [], [], []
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
            metrics.dense_record_metrics(mdp, theta, phi, omega)
            t_old = _best_of(lambda m=mdp, th=theta, p=phi, om=omega: metrics.dense_record_metrics(m, th, p, om), 3)
            dense_sizes.append(S)
            dense_s.append(t_old)
            line += f" | dense {t_old * 1e3:8.2f} ms | ×{t_old / t_new:5.1f}"
        else:
            line += " | dense not run (its P[S, A, S'] alone is 518 MB)"
        if S <= metrics.TAU_MAX_STATES:
            t_tau = _best_of(lambda rec=rec, th=theta, om=omega: rec(th, om, True, 10_000), 2) - t_new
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
    res = {f"record_{S}_s": t for S, t in zip(sizes, sparse_s, strict=True)}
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
        "--train-budget", type=int, default=10_000_000, help="samples per train() run of the old/new comparison"
    )
    a = p.parse_args(argv)
    run(
        samples=a.samples,
        reference_samples=a.reference_samples,
        compile_=not a.no_compile,
        train_budget=a.train_budget,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
