"""Command line: `python -m mac_core train|reproduce|bench ...` (run with --help for the options)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import fields

import numpy as np

from mac_core.experiments.protocols import PAPER_EXPERIMENTS, PROTOCOLS, paper_config, protocol_config
from mac_core.experiments.stats import t_interval
from mac_core.learning.config import METHOD_LABELS as LABELS
from mac_core.learning.config import ConfigError, TrainConfig
from mac_core.model.features import FEATURES
from mac_core.presentation.report import write_report


def _add_config_options(parser: argparse.ArgumentParser, defaults: TrainConfig) -> None:
    for f in fields(TrainConfig):
        default = getattr(defaults, f.name)
        helptext = f"{TrainConfig.help(f.name)} (default: {default})".replace("%", "%%")
        if f.name == "seeds":
            parser.add_argument("--seeds", type=int, nargs="+", default=None, help=helptext)
        elif f.name == "map":
            parser.add_argument("--map", default=None, help=helptext + "; a path to a text file also works")
        else:
            kind = type(default) if isinstance(default, (int, float)) and not isinstance(default, bool) else str
            parser.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=kind, default=None, help=helptext)


def _add_sweep_options(parser: argparse.ArgumentParser) -> None:
    from mac_core.experiments.sweep import CONFIG_OPTIONS, FORMULATIONS

    defaults = TrainConfig()
    for name in CONFIG_OPTIONS:
        default = getattr(defaults, name)
        kind = type(default) if isinstance(default, (int, float)) and not isinstance(default, bool) else str
        helptext = f"{TrainConfig.help(name)} (one or more values)".replace("%", "%%")
        if name == "map":
            helptext = (
                "grids: preset or study-grid names (mac_core.experiments.sweep.STUDY_GRIDS), map files or map text"
            )
        parser.add_argument("--" + name.replace("_", "-"), dest=name, type=kind, nargs="+", default=None, help=helptext)
    parser.add_argument("--lr", type=float, nargs="+", default=None, help="step sizes that set α, β and γ together")
    parser.add_argument(
        "--formulation",
        choices=sorted(FORMULATIONS),
        nargs="+",
        default=None,
        help="continue (the paper), episodes (of 200, the authors' code) or restart (every rollout at S); "
        "sets rollout_start and episode_length together",
    )
    parser.add_argument(
        "--protocol",
        choices=["custom", *sorted(PROTOCOLS)],
        nargs="+",
        default=["custom"],
        help="named protocols to run (fair: each method × setting tuned over --lr on --tune-seeds, then run on "
        "--seeds); default custom (the options as given)",
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds (default 0 1 2)")
    parser.add_argument(
        "--tune-seeds", type=int, nargs="+", default=[1000, 1001], help="fair: tuning seeds (default 1000 1001)"
    )
    parser.add_argument("--out", required=True, help="output folder (sweep.csv goes there)")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    parser.add_argument("--scheduler", default=None, help="a Dask distributed scheduler address, e.g. tcp://host:8786")
    parser.add_argument(
        "--ship-package",
        action="store_true",
        help="with --scheduler: upload this checkout's mac_core to workers that lack it (see docs/cluster.md)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _fail(parser: argparse.ArgumentParser, message: str, status: int = 2) -> int:
    """One line on stderr (no usage, no traceback) and the exit status."""
    print(f"{parser.prog}: error: {' '.join(message.split())}", file=sys.stderr)
    return status


def _folder_problem(option: str, path: str) -> str:
    """Why `path` cannot be the output folder `option` names ("" if it can: it exists or was made, and a
    file can be written there)."""
    import tempfile

    if os.path.exists(path) and not os.path.isdir(path):
        return f"{option} {path}: is a file, not a folder"
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as e:
        return f"{option} {path}: cannot write there ({e.strerror})"
    return ""


def _file_problem(option: str, path: str) -> str:
    """Why the file `path` cannot be written ("" if it can): its folder must exist and take a file."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f"{option} {path}: is a folder, not a file"
    if not os.path.isdir(folder):
        return f"{option} {path}: the folder {folder} does not exist"
    problem = _folder_problem(option, folder)
    return problem.replace(f"{option} {folder}", f"{option} {path}") if problem else ""


def _saved_config(path: str) -> TrainConfig | None:
    """The config saved in `path` (a config JSON or a saved training, older versions too: each field it
    lacks is said on stderr), or None after a one-line error."""
    import json

    from mac_core.learning.trainer import Trainer

    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        notes: list[str] = []
        data = json.loads(text)
        if isinstance(data, dict) and "format" in data:
            config = Trainer.saved_config(text, notes)
        else:
            config = TrainConfig.from_dict(data, notes)
    except OSError as e:
        print(f"python -m mac_core train: error: --config {path}: cannot read it ({e.strerror})", file=sys.stderr)
        return None
    except json.JSONDecodeError as e:
        print(f"python -m mac_core train: error: --config {path}: not a saved config (not JSON: {e})", file=sys.stderr)
        return None
    except (ValueError, ConfigError) as e:
        message = " ".join(str(e).split())
        print(f"python -m mac_core train: error: --config {path}: {message}", file=sys.stderr)
        return None
    for note in notes:
        print(f"note: --config {path}: {note}", file=sys.stderr)
    return config


def _interrupted(parser: argparse.ArgumentParser, e: KeyboardInterrupt, out: str) -> int:
    from mac_core.experiments.sweep import Interrupted

    done = f"{e.done} of {e.total} runs of this sweep done" if isinstance(e, Interrupted) else "stopped"
    print(
        f"{parser.prog}: interrupted: {done}; the finished rows are kept in {out}; "
        "run the same command again to resume",
        file=sys.stderr,
    )
    return 130


def _sweep(args, parser) -> int:
    from mac_core.experiments.sweep import CONFIG_OPTIONS, SweepError, expand, run_fair, run_sweep

    options = {name: getattr(args, name) for name in CONFIG_OPTIONS if getattr(args, name) is not None}
    if args.lr is not None:
        options["lr"] = args.lr
    if args.formulation is not None:
        options["formulation"] = args.formulation
    if args.workers is not None and args.workers < 1:
        return _fail(parser, f"--workers {args.workers}: must be 1 or more")
    problem = _folder_problem("--out", args.out)
    if problem:
        return _fail(parser, problem)
    kw = dict(workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    kw["ship_package"] = args.ship_package
    t0 = time.perf_counter()
    rows = []
    try:
        for protocol in args.protocol:
            if protocol == "fair":
                lrs = options.get("lr") or options.get("lr_actor")
                if not lrs:
                    parser.error("--protocol fair needs the step sizes to tune over: --lr V1 V2 ...")
                rows += run_fair(options, lrs, args.tune_seeds, args.seeds, args.out, **kw)
            else:
                rows += run_sweep(expand(options, args.seeds, protocol=protocol), args.out, desc=protocol, **kw)
    except ConfigError as e:
        parser.error(str(e))
    except SweepError as e:
        return _fail(parser, f"--{e.option} {e}")
    except KeyboardInterrupt as e:
        return _interrupted(parser, e, os.path.join(args.out, "sweep.csv"))
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.1f} s; rows in {os.path.join(args.out, 'sweep.csv')}")
    return 0


def _config_from_args(args, base: TrainConfig) -> TrainConfig:
    changes = {f.name: getattr(args, f.name) for f in fields(TrainConfig) if getattr(args, f.name, None) is not None}
    if "map" in changes and os.path.isfile(changes["map"]):
        with open(changes["map"], encoding="utf-8") as fh:
            changes["map"] = fh.read()
    if "seeds" in changes:
        changes["seeds"] = tuple(changes["seeds"])
    return base.replace(**changes)


class _Progress:
    def __init__(self, label: str):
        self.label, self.t0 = label, time.perf_counter()

    def __call__(self, fraction: float) -> None:
        bar = "#" * int(30 * fraction)
        print(
            f"\r{self.label} [{bar:<30}] {100 * fraction:5.1f}%  {time.perf_counter() - self.t0:6.1f} s",
            end="",
            file=sys.stderr,
        )
        if fraction >= 1:
            print(file=sys.stderr)


def _summary(results) -> list[str]:
    lines = []
    for method in results.config.methods:
        final = results.final(method)
        if len(final) == 0:
            continue
        bounds = (results.j_min if results.j_min is not None else -math.inf, results.j_star)
        i = t_interval(np.clip(final, *bounds), bounds)  # clipped to [the least J of any policy, J*]
        lines.append(
            f"{LABELS[method]:>10}: final J = {i.mean:.5f} (95% {i.low:.5f} to {i.high:.5f}, {i.n} seeds)"
            f" = {i.mean / results.j_star:.3f} J*"
        )
    stops = [f"{k}: {v}" for k, v in results.stops.items() if v]
    return lines + [f"stopped: {s}" for s in stops]


def _write(results, out: str, name: str, title: str) -> None:
    os.makedirs(out, exist_ok=True)
    results.to_csv(os.path.join(out, f"{name}.csv"))
    with open(os.path.join(out, f"{name}.config.json"), "w", encoding="utf-8") as fh:
        fh.write(results.config.to_json())
    write_report(results, os.path.join(out, f"{name}.html"), title)  # the Train page's "Download report"


def _study(args, p_study) -> int:
    """`study`: a run into --out, or with --report-only the report from the findings table."""
    from mac_core.experiments.study import FINDINGS_CSV, PARTS
    from mac_core.experiments.sweep import SweepError
    from mac_core.presentation.study_report import FIGURE_DIR, write_report
    from mac_core.presentation.study_report import main as study_main

    if args.report_only:
        png = None if args.no_png else (args.png or FIGURE_DIR)
        problem = _file_problem("--report", args.report) or (png and _folder_problem("--png", png))
        if problem:
            return _fail(p_study, problem)
        try:
            info = write_report(args.findings or FINDINGS_CSV, args.report, png)
        except FileNotFoundError as e:
            return _fail(p_study, f"--findings {args.findings or FINDINGS_CSV}: {e.strerror or e}")
        except (ImportError, ValueError, RuntimeError) as e:  # plotly's write_image without kaleido or a browser
            return _fail(p_study, f"wrote {args.report}; figures not written ({str(e).splitlines()[0]})", 1)
        print(f"study: wrote {info['report']} and {len(info['figures'])} figures")
        return 0
    if args.rerun_headlines:
        return _rerun_headlines(args, p_study)
    if args.parts.strip(PARTS) or not args.parts:
        return _fail(p_study, f"--parts: one or more of A, B, C and N (e.g. {PARTS}), got {args.parts!r}")
    problem = _folder_problem("--out", args.out) or (args.png and _folder_problem("--png", args.png))
    problem = problem or (args.findings and _file_problem("--findings", args.findings))
    if args.workers is not None and args.workers < 1:
        problem = problem or f"--workers {args.workers}: must be 1 or more"
    if problem:
        return _fail(p_study, problem)
    try:
        info = study_main(
            args.out,
            quick=args.quick,
            png_dir=args.png,
            findings_path=args.findings,
            workers=args.workers,
            scheduler=args.scheduler,
            parts=args.parts,
            **({"features": args.features} if args.features != "tabular" else {}),
            **({"ship_package": True} if args.ship_package else {}),
        )
    except SweepError as e:
        return _fail(p_study, f"--{e.option} {e}")
    except KeyboardInterrupt as e:
        return _interrupted(p_study, e, args.out)
    except OSError as e:
        return _fail(p_study, f"--out {args.out}: cannot write ({e.strerror}: {e.filename}); finished rows are kept")
    wrote = [f"{info[k]} findings in {info[k + '_path']}" for k in ("findings", "networks") if info[k]]
    print(f"study: {'; '.join(wrote) or 'no findings'}; sweeps took {info['wall_time']:.0f} s")
    return 0


def _rerun_headlines(args, p_study) -> int:
    """`study --rerun-headlines`: the headline findings trained again on this code, the table and the report."""
    from mac_core.experiments.study import FINDINGS_CSV
    from mac_core.experiments.sweep import SweepError
    from mac_core.presentation.study_report import FIGURE_DIR, rerun_headlines, sentence, write_report

    findings = args.findings or FINDINGS_CSV
    png = None if args.no_png else (args.png or FIGURE_DIR)
    problem = _folder_problem("--out", args.out) or _file_problem("--findings", findings)
    problem = problem or _file_problem("--report", args.report) or (png and _folder_problem("--png", png))
    if args.workers is not None and args.workers < 1:
        problem = problem or f"--workers {args.workers}: must be 1 or more"
    if problem:
        return _fail(p_study, problem)
    try:
        info = rerun_headlines(args.out, findings, workers=args.workers, scheduler=args.scheduler)
    except FileNotFoundError:
        return _fail(p_study, f"--findings {findings}: no findings table there")
    except SweepError as e:
        return _fail(p_study, f"--{e.option} {e}")
    except KeyboardInterrupt as e:
        return _interrupted(p_study, e, args.out)
    for key, old, new in info["changed"]:
        was, now = (sentence(r).replace("J\\*", "J*") for r in (old, new))
        print(f"{' · '.join(map(str, key))}:\n  was: {was}\n  now: {now}")
    print(
        f"study: {len(info['changed'])} headline findings trained again ({info['runs']:,} runs, "
        f"{info['samples']:,} samples, {info['wall_time']:.0f} s) into {findings}"
    )
    try:
        done = write_report(findings, args.report, png)
    except (ImportError, ValueError, RuntimeError) as e:  # plotly's write_image without kaleido or a browser
        return _fail(p_study, f"wrote {args.report}; figures not written ({str(e).splitlines()[0]})", 1)
    print(f"study: wrote {done['report']} and {len(done['figures'])} figures")
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # its own options (see `python -m mac_core bench --help`)
        from .bench import main as bench_main

        return bench_main(argv[1:]) or 0
    parser = argparse.ArgumentParser(prog="python -m mac_core", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p_train = sub.add_parser("train", help="train MAC and/or vanilla AC; write CSV, config JSON and an HTML report")
    _add_config_options(p_train, TrainConfig())
    p_train.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        default=None,
        help="apply a named protocol's settings first (see mac_core.learning.config.PROTOCOLS); other options override it",
    )
    p_train.add_argument(
        "--config",
        default=None,
        help="start from a saved config (a NAME.config.json, or a saved training); the other options override it",
    )
    p_train.add_argument("--out", default="out", help="output folder (default: out)")
    p_train.add_argument("--name", default="train", help="file name stem (default: train)")

    p_rep = sub.add_parser("reproduce", help="the paper's Figure 1 experiments (fig1a: 6×6, fig1b: 10×10)")
    p_rep.add_argument("experiment", choices=sorted(PAPER_EXPERIMENTS))
    p_rep.add_argument("--out", default="out", help="output folder (default: out)")
    p_rep.add_argument("--budget", type=int, default=None, help="override the samples per run (for a quick look)")
    p_rep.add_argument("--seeds", type=int, nargs="+", default=None, help="override the seeds (default 0 1 2 3 4)")

    sub.add_parser("bench", help="print speed figures of the kernels, the trainer and the exact diagnostics")

    p_sweep = sub.add_parser(
        "sweep",
        help="train every combination of the given values × seeds; one row per run in OUT/sweep.csv (resumable)",
        description="Every option takes several values; the sweep runs their product × --seeds, one single-threaded "
        "run per process on every local core (or on a Dask cluster with --scheduler). Finished rows are kept "
        "and not rerun.",
    )
    _add_sweep_options(p_sweep)

    p_study = sub.add_parser(
        "study",
        help="the reproduction study (paper grids × protocols × formulations; the regime map): sweep rows, "
        "the findings table, PNG figures; --report-only rewrites REPRODUCTION.md from the findings table",
        description="A run writes only under --out (its sweep rows, findings.csv, tables.md) and where --findings "
        "and --png say. --report-only trains nothing: it reads the findings table (default: the committed "
        "mac_core/data/findings.csv) and writes --report and the figures (default: docs/study).",
    )
    p_study.add_argument("--out", default="study", help="folder of the sweep rows (default: study)")
    p_study.add_argument(
        "--png", default=None, help="folder for the PNG figures (default: none; docs/study with --report-only)"
    )
    p_study.add_argument(
        "--findings",
        default=None,
        help="the findings CSV: written by a run (default: OUT/findings.csv), read by --report-only (default: "
        "the app's copy, mac_core/data/findings.csv)",
    )
    p_study.add_argument("--quick", action="store_true", help="a seconds-long version (tiny budgets, few seeds)")
    p_study.add_argument(
        "--features",
        choices=FEATURES,
        default="tabular",
        help="the learners' features for every run (default tabular); mlp: the authors' two-layer ReLU actor and "
        "critic. Sweep rows do not name the features: give mlp its own --out",
    )
    p_study.add_argument(
        "--parts",
        default="ABCN",
        help="A (the paper's grids), B (the regime map and part B′), C (the regime map that reaches answers, "
        "and robustness), N (part A with the authors' networks, into OUT/networks, its findings beside the "
        "findings table), or several (default ABCN); two processes may run parts at once, then one more "
        "`study` run only summarises",
    )
    p_study.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    p_study.add_argument("--scheduler", default=None, help="a Dask distributed scheduler address")
    p_study.add_argument(
        "--report-only",
        action="store_true",
        help="train nothing: rewrite REPRODUCTION.md and its figures from the findings table",
    )
    p_study.add_argument(
        "--report",
        default="REPRODUCTION.md",
        help="with --report-only: the markdown file to write (default: REPRODUCTION.md)",
    )
    p_study.add_argument(
        "--rerun-headlines",
        action="store_true",
        help="train the runs behind the Findings page's headlines again on this code (the study's settings, step "
        "sizes and seeds; sweep rows under --out), write them into the findings table (default: the committed "
        "one) and rewrite --report and the figures",
    )
    p_study.add_argument(
        "--no-png", action="store_true", help="with --report-only or --rerun-headlines: write the markdown only"
    )
    p_study.add_argument(
        "--ship-package", action="store_true", help="with --scheduler: upload this checkout's mac_core to workers"
    )

    args = parser.parse_args(argv)
    if args.command == "sweep":
        return _sweep(args, p_sweep)
    if args.command == "study":
        return _study(args, p_study)

    from mac_core.learning.trainer import train

    try:
        if args.command == "train":
            base = TrainConfig()
            if args.config:
                base = _saved_config(args.config)
                if base is None:
                    return 2
            if args.protocol:
                base = protocol_config(base.replace(map=args.map or base.map), args.protocol)
            config = _config_from_args(args, base)
            name, title = args.name, "MAC vs vanilla actor-critic"
        else:
            overrides = {}
            if args.budget is not None:
                overrides["budget"] = args.budget
            if args.seeds is not None:
                overrides["seeds"] = tuple(args.seeds)
            config = paper_config(args.experiment, **overrides)
            name = args.experiment
            grid = "6×6" if args.experiment == "fig1a" else "10×10"
            title = f"Paper Figure 1{args.experiment[-1]}: {grid} grid, T_max {config.t_max}, lr {config.lr_actor}"
    except ConfigError as e:
        parser.error(str(e))
    command = p_train if args.command == "train" else p_rep
    problem = _folder_problem("--out", args.out)
    if problem:
        return _fail(command, problem)
    t0 = time.perf_counter()
    try:
        results = train(config, progress=_Progress(name))
    except KeyboardInterrupt:
        print(file=sys.stderr)
        print(f"{command.prog}: interrupted: nothing written; run the command again to start over", file=sys.stderr)
        return 130
    wall = time.perf_counter() - t0
    try:
        _write(results, args.out, name, title)
    except OSError as e:
        return _fail(command, f"--out {args.out}: cannot write {e.filename or name} ({e.strerror})", status=1)
    print(
        f"{name}: {config.budget:,} samples × {len(config.seeds)} seeds × {len(config.methods)} methods in {wall:.1f} s"
    )
    print(f"J* = {results.j_star:.5f}")
    for line in _summary(results):
        print(line)
    print(f"wrote {os.path.join(args.out, name)}.csv, .config.json, .html")
    return 0


if __name__ == "__main__":
    sys.exit(main())
