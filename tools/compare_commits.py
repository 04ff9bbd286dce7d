"""`train()` of one commit against another (default: the working tree), alternately: best of a few rounds and the median of the rounds' ratios.

    python tools/compare_commits.py OLD_COMMIT [--new COMMIT] [--budget 10000000] [--rounds 3]

A development script, not part of the package: it checks that a change keeps `mac_core` as fast as the
code it changes. Each version's `mac_core` is extracted with `git archive` into the temp directory (once;
numba caches its compiled code beside it) and runs in its own Python process, so each version runs as it
ships, whatever its layout. The versions alternate, round after round, so both see the same load on the
machine; each process compiles (or loads) its code outside the timing. The setting: paper-10x10, T_max 16,
constant-step SGD, one seed, the exact metrics recorded 500 times (τ_mix 40 times), MAC and vanilla.
Compare the ratios of one run; the absolute figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

CHILD = """
import json, sys, time
from mac_core import TrainConfig, train
fields = json.loads(sys.argv[1])
fields["seeds"] = tuple(fields["seeds"])
train(TrainConfig(**{**fields, "budget": 1_000}))  # compiled or loaded from numba's cache, outside the timing
w0, c0 = time.perf_counter(), time.thread_time()
res = train(TrainConfig(**fields))
wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
n = int(res.table()["samples"].max())
print(json.dumps({"wall": n / wall, "cpu": n / cpu}))
"""


def checkout(commit: str) -> pathlib.Path:
    """A directory holding `mac_core` as it is at `commit` (extracted once into the temp directory)."""
    full = git("rev-parse", "--verify", f"{commit}^{{commit}}").strip()
    base = pathlib.Path(tempfile.gettempdir()) / f"mac-lab-commit-{full[:12]}"
    if not (base / "mac_core").is_dir():
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", full, "mac_core"], capture_output=True, check=True)
        tmp = pathlib.Path(tempfile.mkdtemp(dir=tempfile.gettempdir()))
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=tar.stdout, check=True)
        base.mkdir(exist_ok=True)
        os.replace(tmp / "mac_core", base / "mac_core")
        tmp.rmdir()
    return base


def git(*args: str) -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout
    except FileNotFoundError:
        raise SystemExit("compare_commits: git is not installed") from None
    except subprocess.CalledProcessError as e:
        raise SystemExit(f"compare_commits: git {' '.join(args)}: {e.stderr.strip()}") from None


def time_train(path: pathlib.Path, fields: dict) -> dict:
    """{"wall", "cpu"}: samples per wall and per CPU second of `train()` of the `mac_core` under `path`."""
    env = {**os.environ, "PYTHONPATH": str(path)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(fields)], env=env, cwd=path, capture_output=True, text=True
    )
    if out.returncode != 0:
        raise SystemExit(f"compare_commits: train() of {path} failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout.splitlines()[-1])


def compare(old: pathlib.Path, new: pathlib.Path, budget: int, rounds: int, out=print) -> dict:
    """Per method: the best figures of each version and the median of the rounds' new/old ratios (each round
    runs old then new, so a ratio compares two runs a few seconds apart: robust to the machine's speed drifting)."""
    res = {}
    for method in ("mac", "vanilla"):
        fields = dict(map="paper-10x10", method=method, t_max=16, seeds=[0], budget=budget)
        best = {"old": {"wall": 0.0, "cpu": 0.0}, "new": {"wall": 0.0, "cpu": 0.0}}
        ratios = []
        for _ in range(rounds):
            r = {name: time_train(path, fields) for name, path in (("old", old), ("new", new))}
            for name in ("old", "new"):
                best[name] = {k: max(best[name][k], r[name][k]) for k in ("wall", "cpu")}
            ratios.append(r["new"]["cpu"] / r["old"]["cpu"])
        o, n = best["old"], best["new"]
        res[method] = {**best, "ratio": statistics.median(ratios), "ratios": ratios}
        out(
            f"  {method:8s} old {o['cpu'] / 1e6:5.2f} M/s CPU | new {n['cpu'] / 1e6:5.2f} M/s CPU (best of {rounds}) | "
            f"new/old per round: median ×{res[method]['ratio']:.2f} (×{min(ratios):.2f} to ×{max(ratios):.2f})"
        )
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", metavar="OLD_COMMIT", help="the commit to compare against (any name git knows)")
    p.add_argument("--new", metavar="COMMIT", help="the commit to compare (default: this working tree)")
    p.add_argument("--budget", type=int, default=10_000_000, help="samples per train() run (default 10M)")
    p.add_argument("--rounds", type=int, default=3, help="rounds, old and new alternately; best of them (default 3)")
    a = p.parse_args(argv)
    if a.budget < 1_000 or a.rounds < 1:
        p.error("--budget must be at least 1000 and --rounds at least 1")
    old = checkout(a.old)
    new = checkout(a.new) if a.new else ROOT
    print(
        f"train(): paper-10x10, T_max 16, constant SGD, 1 seed × {a.budget / 1e6:g}M samples, 500 records "
        f"(40 with τ_mix); best of {a.rounds}, alternately; old = {a.old}, new = {a.new or 'the working tree'}"
    )
    compare(old, new, a.budget, a.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
