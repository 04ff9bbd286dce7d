"""Sweeps: every combination of several values of the config options × seeds, one run a row of `sweep.csv`.

`expand(options, seeds)` turns {"map": [...], "method": [...], "lr": [...], ...} into runs (one method and
one seed each, duplicates folded: MAC ignores `vanilla_rollout`, vanilla with a fixed N ignores `t_max`);
`run_sweep(runs, out)` trains them, one single-threaded run per process on every local core (or on a Dask
distributed cluster with `scheduler=ADDRESS`), appends a row to `out/sweep.csv` as each finishes, and skips
the runs whose row is already there (a sweep resumes where it stopped). `run_fair` is the `fair` protocol:
each method × setting gets its own best step size from one grid of values, chosen on tuning seeds by the
area under J/J*, then reported on fresh seeds.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import itertools
import json
import math
import os
import signal
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import fields
from functools import cache

from tqdm import tqdm

from mac_core.experiments.protocols import protocol_config
from mac_core.learning.config import ConfigError, TrainConfig
from mac_core.model.grid import PRESETS, GridSpec

COLUMNS = (
    "map",
    "tau_mix_uniform",
    "j_star",
    "protocol",
    "phase",
    "rollout_start",
    "episode_length",
    "method",
    "t_max",
    "mlmc_variant",
    "vanilla_rollout",
    "optimizer",
    "schedule",
    "lr_actor",
    "lr_critic",
    "lr_reward",
    "seed",
    "budget",
    "final_j_ratio",
    "auc_j_ratio",
    "samples_to_50",
    "samples_to_90",
    "collapsed_at",
    "stop_reason",
    "wall_time",
    "run_id",
)
"""Columns of sweep.csv. J ratios are to J*; samples_to_* and collapsed_at are empty where not reached."""
FORMULATIONS = {
    "continue": dict(rollout_start="continue", episode_length=0),
    "episodes": dict(rollout_start="continue", episode_length=200),
    "restart": dict(rollout_start="restart", episode_length=0),
}
"""Shorthands of `--formulation`: the paper's continuing chain, the authors' episodes of 200, every rollout at S."""
RECORD_POINTS = 100
"""Exact records per sweep run (J only: a sweep computes no τ_mix along the way)."""
CONFIG_OPTIONS = tuple(f.name for f in fields(TrainConfig) if f.name not in ("seeds", "record_points", "tau_points"))


# -- grids ---------------------------------------------------------------------------------------------
def _serpentine(n_rows: int, width: int) -> str:
    rows = []
    for r in range(n_rows):
        if r % 2 == 0:
            rows.append("." * width)
        else:
            rows.append("#" * (width - 1) + "." if (r // 2) % 2 == 0 else "." + "#" * (width - 1))
    rows[0] = "S" + rows[0][1:]
    last = rows[-1]
    rows[-1] = last[:-1] + "G" if ((n_rows - 1) // 2) % 2 == 0 else "G" + last[1:]
    return "\n".join(rows)


def _side_room(width: int, height: int, sticky: bool = False) -> str:
    """S and G five steps apart on the top row, above a room of `width` × `height` cells (sticky ones, with
    `sticky`) behind a one-cell door: slow to mix (a uniform walker lingers in the room), quick to solve."""
    top = "S....G" + "#" * (width - 6)
    door = "#." + "#" * (width - 2)
    return "\n".join([top, door, *[("~" if sticky else ".") * width] * height])


def _four_rooms_near() -> str:
    """The `four-rooms` preset with its goal moved five steps from S, inside S's own room: the other three rooms
    behind their doors keep the chain slow to mix, while every rollout from S can reach the goal."""
    rows = [list(row) for row in PRESETS["four-rooms"].to_text().replace("G", ".").splitlines()]
    rows[2][3] = "G"
    return "\n".join("".join(row) for row in rows)


STUDY_GRIDS = {
    "serpentine-7x8": GridSpec.from_text(_serpentine(7, 8), name="serpentine-7x8"),
    "serpentine-9x10": GridSpec.from_text(_serpentine(9, 10), name="serpentine-9x10"),
    "serpentine-11x12": GridSpec.from_text(_serpentine(11, 12), name="serpentine-11x12"),
    "sticky-corridor-20": GridSpec.from_text("S" + "~" * 18 + "G", name="sticky-corridor-20", stick=0.9),
    "sticky-corridor-30": GridSpec.from_text("S" + "~" * 28 + "G", name="sticky-corridor-30", stick=0.9),
    "sticky-corridor-30-95": GridSpec.from_text("S" + "~" * 28 + "G", name="sticky-corridor-30-95", stick=0.95),
    "side-room-8x6": GridSpec.from_text(_side_room(8, 6), name="side-room-8x6"),
    "side-room-20x14": GridSpec.from_text(_side_room(20, 14), name="side-room-20x14"),
    "four-rooms-near": GridSpec.from_text(_four_rooms_near(), name="four-rooms-near"),
    "sticky-room-6x3": GridSpec.from_text(_side_room(6, 3, sticky=True), name="sticky-room-6x3", stick=0.9),
    "sticky-room-8x4": GridSpec.from_text(_side_room(8, 4, sticky=True), name="sticky-room-8x4", stick=0.9),
    "sticky-room-8x4-97": GridSpec.from_text(_side_room(8, 4, sticky=True), name="sticky-room-8x4-97", stick=0.97),
    "sticky-room-8x4-99": GridSpec.from_text(_side_room(8, 4, sticky=True), name="sticky-room-8x4-99", stick=0.99),
}
"""Slow-mixing grids of the regime map besides the presets: serpentine corridors (one path, folded), 1-wide
corridors of sticky cells (a move succeeds with probability 1 - stick), and side rooms (plain or sticky, or the
three other rooms of `four-rooms`) beside a goal five steps from S, whose chains mix slowly though every rollout
from S can reach the goal."""


def config_map(name_or_text: str) -> str | GridSpec:
    """What a TrainConfig's `map` is for a grid of a sweep: a preset by its name, any other grid (a study
    grid, a map file, map text) as its GridSpec."""
    return name_or_text if name_or_text in PRESETS else grid(name_or_text)


def grid(name_or_text: str) -> GridSpec:
    """A preset, a study grid, a path to a map file, or map text."""
    if name_or_text in PRESETS:
        return PRESETS[name_or_text]
    if name_or_text in STUDY_GRIDS:
        return STUDY_GRIDS[name_or_text]
    if "\n" not in name_or_text and os.path.isfile(name_or_text):
        with open(name_or_text, encoding="utf-8") as fh:
            return GridSpec.from_text(fh.read())
    return TrainConfig(map=name_or_text).grid_spec()


@cache
def _grid_facts(spec_json: str) -> tuple[float, float]:
    """(τ_mix of the uniform policy (inf if not mixed by 100,000), J*) of a grid, once per process."""
    from mac_core.model.mdp import TabularMDP
    from mac_core.truth import exact

    mdp = TabularMDP.from_grid(GridSpec.from_json(spec_json))
    tau = exact.mixing_time(mdp, exact.uniform_policy(mdp), cap=100_000)
    return (math.inf if tau is None else float(tau)), float(exact.optimal_average_reward(mdp)[0])


# -- expanding options into runs ----------------------------------------------------------------------
def expand(options: dict[str, Iterable], seeds: Iterable[int], protocol: str = "custom", phase: str = "report"):
    """The runs of the product of `options` (TrainConfig field -> values; also "lr" for all three step sizes,
    "formulation" for rollout_start + episode_length) × `seeds`, each a dict {"config": fields, "protocol",
    "phase", "map_name"}, with duplicates folded. A `protocol` other than "custom" is applied first (on the
    paper's grids `paper` and `authors-code` set the paper's step size) and the options override it."""
    options = {k: list(v) for k, v in options.items()}
    for k in options:
        if k not in CONFIG_OPTIONS and k not in ("lr", "formulation"):
            raise ConfigError(f"{k}: not a sweep option (options: {', '.join(CONFIG_OPTIONS)}, lr, formulation)")
    if len(set(options.get("features", ()))) > 1:
        raise ConfigError(
            "features: one value per sweep (sweep.csv's rows do not name the features, and the fair protocol "
            "would tune different kinds together); run each in its own --out"
        )
    options.setdefault("map", ["paper-10x10"])
    options.setdefault("method", ["mac", "vanilla"])
    keys = list(options)
    runs, seen = [], set()
    for values in itertools.product(*(options[k] for k in keys)):
        choice = dict(zip(keys, values, strict=True))
        map_name = choice.pop("map")
        method_value = choice.pop("method")
        methods = ("mac", "vanilla") if method_value == "both" else (method_value,)
        if "lr" in choice:
            lr = choice.pop("lr")
            choice.update(lr_actor=lr, lr_critic=lr, lr_reward=lr)
        if "formulation" in choice:
            f = choice.pop("formulation")
            if f not in FORMULATIONS:
                raise ConfigError(f"formulation: must be one of {', '.join(FORMULATIONS)}, got {f!r}")
            choice.update(FORMULATIONS[f])
        for method in methods:
            base = TrainConfig(map=config_map(map_name), method=method)
            if protocol != "custom":
                base = protocol_config(base, protocol)
            cfg = _normalise(base.replace(**choice, record_points=RECORD_POINTS, tau_points=0))
            for seed in seeds:
                run = {"config": cfg.replace(seeds=(int(seed),)).to_dict(), "protocol": protocol, "phase": phase}
                run["map_name"] = map_name if (map_name in PRESETS or map_name in STUDY_GRIDS) else cfg.grid_spec().name
                run["run_id"] = run_id(run)
                if run["run_id"] not in seen:
                    seen.add(run["run_id"])
                    runs.append(run)
    return runs


def _normalise(cfg: TrainConfig) -> TrainConfig:
    """Fold settings a method does not read, so equal runs get equal ids."""
    if cfg.method == "mac":
        return cfg.replace(vanilla_rollout=0)
    changes = {}
    if cfg.vanilla_rollout:  # a fixed N: T_max and the level rule are not read
        changes.update(t_max=TrainConfig.t_max, mlmc_variant=TrainConfig.mlmc_variant)
    if cfg.optimizer == "adagrad-mac":
        changes["optimizer"] = "sgd"
    return cfg.replace(**changes)


def run_id(run: dict) -> str:
    """A stable id of a run (its config, protocol and phase): the key that makes a sweep resumable."""
    key = json.dumps([run["config"], run["protocol"], run["phase"]], sort_keys=True)
    return hashlib.sha1(key.encode()).hexdigest()[:16]


# -- one run ------------------------------------------------------------------------------------------------
def run_one(run: dict) -> dict:
    """Train one run (single-threaded) and return its sweep.csv row."""
    import time

    from mac_core.learning.trainer import Trainer

    cfg = TrainConfig.from_dict(run["config"])
    t0 = time.perf_counter()
    trainer = Trainer(cfg)
    while not trainer.done:
        trainer.advance(cfg.budget, workers=1)
    res = trainer.results()
    key = (cfg.method, cfg.seeds[0])
    final = res.final(cfg.method)
    to50, to90 = res.samples_to(0.5)[key], res.samples_to(0.9)[key]
    return {
        **_describe(run),
        "phase": run["phase"],
        "lr_actor": cfg.lr_actor,
        "lr_critic": cfg.lr_critic,
        "lr_reward": cfg.lr_reward,
        "seed": cfg.seeds[0],
        "final_j_ratio": float(final[-1]) / res.j_star if len(final) else math.nan,
        "auc_j_ratio": res.auc()[key],
        "samples_to_50": "" if math.isnan(to50) else int(to50),
        "samples_to_90": "" if math.isnan(to90) else int(to90),
        "collapsed_at": res.collapsed.get(f"{cfg.method}/{cfg.seeds[0]}", ""),
        "stop_reason": res.stops.get(f"{cfg.method}/{cfg.seeds[0]}", ""),
        "wall_time": round(time.perf_counter() - t0, 3),
        "run_id": run["run_id"],
    }


def _init_worker() -> None:
    # one run per process, each single-threaded: BLAS threads would fight the other processes for the cores
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers


# -- many runs ------------------------------------------------------------------------------------------------
class SweepError(Exception):
    """A sweep cannot start or go on; `option` is the CLI option the message is about ("out", "scheduler")."""

    def __init__(self, option: str, message: str):
        super().__init__(message)
        self.option = option


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep: `done` of `total` runs have their row in `path` (the rest run on a resume)."""

    def __init__(self, done: int, total: int, path: str):
        super().__init__(f"{done} of {total} runs done")
        self.done, self.total, self.path = done, total, path


SYNC_SECONDS = 2.0
"""A row is on disk (fsynced) at most this long after it was written."""


def read_rows(path: str) -> list[dict]:
    """The rows of a sweep.csv (as strings), [] if there is none. A line that does not have every column (a
    row cut short by a crash) is not a row."""
    if not os.path.isfile(path):
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [r for r in rows if None not in r and None not in r.values()]


def repair(path: str) -> str:
    """Set aside the lines of a sweep.csv that are not whole rows (a line cut short by a crash mid-write,
    or a row without every column) into `path + ".torn"`, keeping the whole rows in place; returns what
    was done ("" when the file was whole)."""
    if not os.path.isfile(path):
        return ""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data:
        return ""
    lines = data.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    header, bad, good = None, [], []
    for line in lines:
        if header is None:
            header = line
            good.append(line)
            continue
        fields_ = next(csv.reader([line.decode("utf-8", "replace")]), [])
        (good if len(fields_) == len(COLUMNS) else bad).append(line)
    if tail:
        bad.append(tail)
    if header is not None and header.decode("utf-8", "replace").strip() != ",".join(COLUMNS):
        raise SweepError("out", f"{path}: not a sweep.csv of this version (its columns differ); give another --out")
    if not bad:
        return ""
    side = path + ".torn"
    with open(side, "ab") as fh:
        fh.write(b"".join(line + b"\n" for line in bad))
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        fh.write(b"".join(line + b"\n" for line in good))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    what = (
        "its last line was cut short (a crash mid-write?)"
        if tail and len(bad) == 1
        else f"{len(bad)} lines were not whole rows"
    )
    return f"{path}: {what}; set aside in {side}, those runs are trained again"


class _RowLog:
    """sweep.csv opened for appending: each row goes out in one write of one whole line, and is fsynced
    within `SYNC_SECONDS` (a timer syncs the last rows of a quiet spell)."""

    def __init__(self, path: str):
        import threading

        new = not os.path.isfile(path) or os.path.getsize(path) == 0
        self.fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self.lock = threading.Lock()
        self.synced, self.timer = 0.0, None
        if new:
            self._write(",".join(COLUMNS) + "\r\n")
            self.sync()

    def _write(self, line: str) -> None:
        data = line.encode("utf-8")
        while data:  # os.write writes a whole line at once, short of a full disk (which raises)
            data = data[os.write(self.fd, data) :]

    def append(self, row: dict) -> None:
        import io
        import threading
        import time

        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=COLUMNS).writerow(row)
        with self.lock:
            self._write(buf.getvalue())
            if time.monotonic() - self.synced >= SYNC_SECONDS:
                self._sync()
            elif self.timer is None:
                self.timer = threading.Timer(SYNC_SECONDS, self.sync)
                self.timer.daemon = True
                self.timer.start()

    def _sync(self) -> None:
        import time

        os.fsync(self.fd)
        self.synced = time.monotonic()

    def sync(self) -> None:
        with self.lock:
            self.timer = None
            if self.fd >= 0:
                self._sync()

    def close(self) -> None:
        with self.lock:
            if self.timer is not None:
                self.timer.cancel()
                self.timer = None
            if self.fd >= 0:
                try:
                    os.fsync(self.fd)
                finally:
                    os.close(self.fd)
                    self.fd = -1


class _FolderLock:
    """One sweep at a time per sweep.csv: an exclusive POSIX lock (`lockf`) on `path + ".lock"`, which the
    system drops when its process ends however it ends (a lock file left by a dead sweep does not block).
    A POSIX lock belongs to the process, not to the open file: the pool's worker processes, forked while it
    is held, share the file but not the lock, so the next sweep on the same pool can take it. The file says
    who holds it, for the message the next sweep gives."""

    def __init__(self, path: str):
        self.path = path + ".lock"
        self.fd = -1

    def __enter__(self):
        import fcntl
        import socket
        import sys
        import time

        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno not in (errno.EACCES, errno.EAGAIN):
                os.close(fd)
                raise
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "a process that has not said"
            os.close(fd)
            raise SweepError(
                "out",
                f"{os.path.dirname(self.path) or '.'}: another sweep is writing there ({holder}); "
                "wait for it to finish, or give another --out",
            ) from None
        os.ftruncate(fd, 0)
        who = f"pid {os.getpid()} on {socket.gethostname()}, since {time.strftime('%H:%M:%S')}: "
        who += " ".join(sys.argv[:1] + sys.argv[1:])[:300]
        os.pwrite(fd, who.encode("utf-8"), 0)
        self.fd = fd
        return self

    def __exit__(self, *exc):
        os.close(self.fd)  # closing releases the lock
        self.fd = -1


def run_sweep(
    runs: list[dict],
    out: str,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "sweep",
    pool=None,
    ship_package: bool = False,
) -> list[dict]:
    """Train the runs whose row is not yet in `out/sweep.csv`, appending each row as it finishes; returns
    every row of this sweep (finished before or now). `workers` processes (default: every local core), or
    the Dask distributed cluster at `scheduler` (e.g. "tcp://10.0.0.5:8786"; with `ship_package` this
    checkout of mac_core is uploaded to its workers), or an executor `pool` that the caller keeps open
    across several sweeps (`local_pool`).

    Nothing finished is lost: a line cut short by a crash is set aside (`repair`), each row is written whole
    and fsynced within `SYNC_SECONDS`, a second sweep into the same folder is refused (`SweepError`), a run
    that raises gets a row whose `stop_reason` says so, and Ctrl-C stops the workers and raises
    `Interrupted` with the count of runs done."""
    import sys

    if os.path.exists(out) and not os.path.isdir(out):
        raise SweepError("out", f"{out}: is a file, not a folder")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise SweepError("out", f"{out}: cannot create the folder ({e.strerror})") from None
    path = os.path.join(out, "sweep.csv")
    try:
        with _FolderLock(path):
            note = repair(path)
            if note:
                print(note, file=sys.stderr)
            return _append_rows(runs, path, workers, scheduler, progress, desc, pool, ship_package)
    except OSError as e:
        if isinstance(e, PermissionError) or e.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES):
            kept = len(read_rows(path))
            raise SweepError(
                "out", f"{out}: cannot write there ({e.strerror}); the {kept} rows written so far are kept"
            ) from None
        raise


def _append_rows(runs, path, workers, scheduler, progress, desc, pool, ship_package) -> list[dict]:
    from contextlib import ExitStack

    done = {r["run_id"]: r for r in read_rows(path)}
    todo = [r for r in runs if r["run_id"] not in done]
    with ExitStack() as stack:
        client = None
        if scheduler and todo:  # connected and checked before anything is written or shown
            from mac_core.experiments.cluster import connect

            client = stack.enter_context(connect(scheduler, ship_package))
        log = _RowLog(path)
        bar = tqdm(total=len(runs), initial=len(runs) - len(todo), desc=desc, unit="run", disable=not progress)
        try:
            for row in _execute(todo, workers, client, pool):
                log.append(row)
                done[row["run_id"]] = {k: str(v) for k, v in row.items()}
                bar.update(1)
        except KeyboardInterrupt:
            raise Interrupted(sum(r["run_id"] in done for r in runs), len(runs), path) from None
        finally:
            bar.close()
            log.close()
    return [done[r["run_id"]] for r in runs]


def local_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """Processes for several sweeps in a row (each loads the compiled kernel once): `with local_pool() as p:`."""
    return ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, initializer=_init_worker)


def run_or_error(run: dict) -> dict:
    """`run_one`, or for a run that raises, its row with the error as `stop_reason` (the sweep goes on)."""
    try:
        return run_one(run)
    except Exception as e:  # noqa: BLE001 - any failure of one run is recorded in its row
        return error_row(run, e)


def error_row(run: dict, err: BaseException) -> dict:
    """The row of a run that failed with `err`: its settings, no results, `stop_reason` "error: ..."."""
    try:
        row = {**_describe(run), "phase": run["phase"], "seed": run["config"]["seeds"][0]}
        row.update({k: run["config"][k] for k in ("lr_actor", "lr_critic", "lr_reward")})
    except Exception:  # noqa: BLE001 - the settings themselves may be what fails
        row = {"map": run.get("map_name", ""), "protocol": run.get("protocol", ""), "phase": run.get("phase", "")}
    message = " ".join(f"{type(err).__name__}: {err}".split())[:300]
    return {**{k: "" for k in COLUMNS}, **row, "stop_reason": f"error: {message}", "run_id": run["run_id"]}


def _stop_processes(pool: ProcessPoolExecutor) -> None:
    """Kill a pool's worker processes at once (Ctrl-C): `shutdown` would wait for the runs they are on."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):  # no public way before Python 3.14
        proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)


def _on_pool(pool: ProcessPoolExecutor, todo: list[dict]):
    futures = [pool.submit(run_or_error, run) for run in todo]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    except BaseException:
        _stop_processes(pool)
        raise


def _execute(todo: list[dict], workers: int | None, client=None, pool=None):
    """Yield the rows of `todo` as they finish (longest runs first, so the cores stay busy to the end), on
    the Dask `client`'s cluster, the executor `pool`, or `workers` local processes."""
    if not todo:
        return
    todo = sorted(todo, key=lambda r: -r["config"]["budget"])
    if pool is not None:
        yield from _on_pool(pool, todo)
        return
    if client is not None:
        from distributed import KilledWorker
        from distributed import as_completed as dask_completed

        futures = client.map(run_or_error, todo, pure=False)
        runs = dict(zip((f.key for f in futures), todo, strict=True))
        for fut in dask_completed(futures):
            try:
                row = fut.result()
            except KilledWorker as e:  # the run took down every worker that tried it: a result of the run
                row = error_row(runs[fut.key], e)
            except Exception as e:  # noqa: BLE001 - the cluster, not the run (run_or_error catches the run's)
                message = " ".join(f"{type(e).__name__}: {e}".split())[:300]
                raise SweepError(
                    "scheduler", f"{client.scheduler.address}: the cluster failed a run ({message})"
                ) from None
            yield row
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for run in todo:
            yield run_or_error(run)
        return
    with local_pool(workers) as own:
        yield from _on_pool(own, todo)


def _group_key(row: dict, with_budget: bool = True) -> tuple:
    """What a tuned step size is chosen for: every setting but the step sizes and the seed."""
    skip = {"lr_actor", "lr_critic", "lr_reward", "seed", "final_j_ratio", "auc_j_ratio", "samples_to_50"}
    skip |= {"samples_to_90", "collapsed_at", "stop_reason", "wall_time", "run_id", "phase"}
    if not with_budget:
        skip.add("budget")
    return tuple((k, str(row[k])) for k in COLUMNS if k not in skip)


def step_size_scores(rows: list[dict], with_budget: bool = True) -> dict[tuple, dict[float, float]]:
    """{group: {lr_actor: the mean area under J/J* of its tuning runs}} (a diverged or collapsed run counts
    with its area so far)."""
    by: dict[tuple, dict[float, list[float]]] = {}
    for row in rows:
        auc = float(row["auc_j_ratio"]) if row["auc_j_ratio"] not in ("", "nan") else 0.0
        by.setdefault(_group_key(row, with_budget), {}).setdefault(float(row["lr_actor"]), []).append(auc)
    return {g: {lr: sum(aucs) / len(aucs) for lr, aucs in lrs.items()} for g, lrs in by.items()}


def best_step_sizes(rows: list[dict], with_budget: bool = True) -> dict[tuple, float]:
    """{group: the lr_actor with the highest `step_size_scores` (the smaller one on a tie)}."""
    return {g: max(s, key=lambda lr: (s[lr], -lr)) for g, s in step_size_scores(rows, with_budget).items()}


def run_fair(
    options: dict[str, Iterable],
    lrs: Iterable[float],
    tune_seeds: Iterable[int],
    seeds: Iterable[int],
    out: str,
    report_budgets: Iterable[int] | None = None,
    **kw,
) -> list[dict]:
    """The `fair` protocol: tune (every lr in `lrs` × `tune_seeds`), pick each group's best lr by mean area
    under J/J*, then report that lr on the fresh `seeds`. Returns the report rows. With `report_budgets`,
    the step sizes tuned at `options["budget"]` are reported at those budgets instead."""
    options = {k: v for k, v in options.items() if k not in ("lr", "lr_actor", "lr_critic", "lr_reward")}
    tune = expand({**options, "lr": list(lrs)}, tune_seeds, protocol="fair", phase="tune")
    tuned = run_sweep(tune, out, desc="fair: tuning", **kw)
    with_budget = report_budgets is None
    best = best_step_sizes(tuned, with_budget)
    if report_budgets is not None:
        options = {**options, "budget": list(report_budgets)}
    report = []
    for run in expand({**options, "lr": list(lrs)}, [next(iter(seeds))], protocol="fair", phase="report"):
        probe = {k: "" for k in COLUMNS}
        probe.update(_describe(run))
        lr = best.get(_group_key(probe, with_budget))
        if lr is None or float(run["config"]["lr_actor"]) != lr:
            continue
        for seed in seeds:
            r = {**run, "config": {**run["config"], "seeds": [int(seed)]}}
            r["run_id"] = run_id(r)
            report.append(r)
    return run_sweep(report, out, desc="fair: report", **kw)


def _describe(run: dict) -> dict:
    """The setting columns of a run's row, without training it (for matching a tuned group)."""
    from mac_core.learning.estimators import default_vanilla_rollout

    cfg = TrainConfig.from_dict(run["config"])
    tau, j_star = _grid_facts(cfg.grid_spec().to_json())
    is_mac = cfg.method == "mac"
    return {
        "map": run["map_name"],
        "tau_mix_uniform": tau,
        "j_star": j_star,
        "protocol": run["protocol"],
        "rollout_start": cfg.rollout_start,
        "episode_length": cfg.episode_length,
        "method": cfg.method,
        "t_max": cfg.t_max if is_mac else "",
        "mlmc_variant": cfg.mlmc_variant if is_mac else "",
        "vanilla_rollout": ""
        if is_mac
        else cfg.vanilla_rollout or default_vanilla_rollout(cfg.t_max, cfg.mlmc_variant),
        "optimizer": ("adagrad" if is_mac else "sgd") if cfg.optimizer == "adagrad-mac" else cfg.optimizer,
        "schedule": cfg.schedule,
        "budget": cfg.budget,
    }


def row_config(row: dict) -> TrainConfig:
    """The TrainConfig (one method, one seed) of a sweep.csv row: `_describe` read backwards."""
    settings = {"t_max": int(row["t_max"]), "mlmc_variant": row["mlmc_variant"]} if row["method"] == "mac" else {}
    return TrainConfig(
        map=config_map(row["map"]),
        method=row["method"],
        rollout_start=row["rollout_start"],
        episode_length=int(row["episode_length"]),
        vanilla_rollout=0 if settings else int(row["vanilla_rollout"]),
        optimizer=row["optimizer"],
        schedule=row["schedule"],
        lr_actor=float(row["lr_actor"]),
        lr_critic=float(row["lr_critic"]),
        lr_reward=float(row["lr_reward"]),
        budget=int(row["budget"]),
        seeds=(int(row["seed"]),),
        **settings,
    )
