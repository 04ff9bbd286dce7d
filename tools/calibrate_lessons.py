"""Measure lesson 3's quoted numbers on seeds the lesson does not use, and write them to the lesson data.

    python tools/calibrate_lessons.py [--seeds 100-109] [--out mac_core/data/lesson_calibration.csv]

Each of lesson 3's experiments (`lessons.CLAIM_CONFIGS`) is trained with its seeds replaced by the
calibration seeds (100 to 109 by default: ten seeds, the most a config takes, none of them the lesson's
0, 1, 2), and one row per experiment and seed is written: each method's final J/J* and the updates it made,
and the config that ran. The lesson's step texts quote the mean and spread of these rows, and its checks
assert that the lesson's own seeds agree with them within a tolerance derived from their variance (see
`lessons.calibrated`). Rerun this after changing one of those experiments: the lesson tests fail while the
committed rows were made with another config. A development script, not part of the package; it takes a few
minutes on two cores.
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mac_core.learning.trainer import train  # noqa: E402
from mac_core.presentation import lessons  # noqa: E402

COLUMNS = ("step", "seed", "mac", "vanilla", "mac_updates", "vanilla_updates", "config")


def _seeds(text: str) -> tuple[int, ...]:
    try:
        lo, _, hi = text.partition("-")
        seeds = tuple(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise SystemExit(f"--seeds: expected a range like 100-109, got {text!r}") from None
    if not 2 <= len(seeds) <= 10:
        raise SystemExit(f"--seeds: give 2 to 10 seeds, got {len(seeds)}")
    return seeds


def _last_updates(results, method: str, seed: int) -> int:
    t = results.table()
    sel = (t["method"] == method) & (t["seed"] == seed)
    return int(t["iterations"][sel][-1])


def calibrate(seeds: tuple[int, ...]) -> list[dict]:
    """One row per lesson-3 experiment and calibration seed."""
    rows = []
    for name, config in lessons.CLAIM_CONFIGS:
        cfg = config.replace(seeds=seeds)
        t0 = time.perf_counter()
        r = train(cfg)
        finals = {m: r.final(m) / r.j_star for m in cfg.methods}
        for i, seed in enumerate(seeds):
            rows.append(
                {
                    "step": name,
                    "seed": seed,
                    **{m: repr(float(finals[m][i])) for m in cfg.methods},
                    **{f"{m}_updates": _last_updates(r, m, seed) for m in cfg.methods},
                    "config": json.dumps(cfg.to_dict(), separators=(",", ":")),
                }
            )
        print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100-109", help="calibration seeds, a range (default 100-109)")
    ap.add_argument("--out", default=str(ROOT / "mac_core" / "data" / "lesson_calibration.csv"))
    args = ap.parse_args(argv)
    seeds = _seeds(args.seeds)
    if set(seeds) & {s for _, c in lessons.CLAIM_CONFIGS for s in c.seeds}:
        raise SystemExit("--seeds: the calibration seeds must not be the lesson's own")
    rows = calibrate(seeds)
    with open(args.out, "w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
