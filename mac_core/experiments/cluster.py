"""Sweeps on a Dask distributed cluster: connect within a deadline, check before submitting anything that
every worker runs the same mac_core code and numba as this machine (or upload this checkout to them), and
say which worker is wrong and how to fix it. docs/cluster.md walks through the whole set-up.
"""

from __future__ import annotations

import builtins
import os
import types
from contextlib import contextmanager

CONNECT_SECONDS = 3.0
"""How long the sweep waits for the scheduler to answer and for a first worker to join."""


def probe() -> dict:
    """What a Python process runs: its host and interpreter, numba's version, and a fingerprint of the
    mac_core it imports (a hash of its .py files), or why it cannot import it. Self-contained (imports
    inside), so that a copy of it can run on a worker that has no mac_core."""
    import hashlib
    import os
    import platform
    import sys

    info = {
        "host": platform.node(),
        "python": f"{sys.version_info[0]}.{sys.version_info[1]}",
        "executable": sys.executable,
    }
    try:
        import numba

        info["numba"] = numba.__version__
    except Exception as e:  # noqa: BLE001 - reported, not raised
        info["numba"] = f"missing ({type(e).__name__})"
    try:
        import mac_core
    except Exception as e:  # noqa: BLE001 - reported, not raised
        info["mac_core"], info["error"] = None, f"{type(e).__name__}: {e}"
        return info
    root = os.path.dirname(os.path.abspath(mac_core.__file__))
    digest = hashlib.sha1()
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            full = os.path.join(folder, name)
            digest.update(os.path.relpath(full, root).replace(os.sep, "/").encode())
            with open(full, "rb") as fh:
                digest.update(fh.read())
    info["mac_core"], info["path"] = digest.hexdigest()[:12], root
    return info


def _portable(fn):
    """A copy of a self-contained function that pickles by value (its module is not named), so a worker
    without mac_core can run it."""
    return types.FunctionType(fn.__code__, {"__builtins__": builtins}, fn.__name__)


def worker_problems(client) -> list[str]:
    """One sentence per worker that does not run this machine's mac_core, numba and Python (minor), and
    one for the scheduler if it cannot read the runs (it unpickles each run's task: it needs mac_core)."""
    here = probe()
    problems = []
    found = sorted(client.run(_portable(probe)).items())
    found.append(("", client.run_on_scheduler(_portable(probe))))
    for address, info in found:
        who = f"worker {address}" if address else f"the scheduler {client.scheduler.address}"
        where = f"{who} ({info['host']}, {info['executable']})"
        wrong = []
        if info["mac_core"] is None:
            wrong.append(f"cannot import mac_core ({info['error']})")
        elif info["mac_core"] != here["mac_core"]:
            wrong.append(f"runs other mac_core code ({info['path']}: {info['mac_core']}, here {here['mac_core']})")
        if address and info["numba"] != here["numba"]:
            wrong.append(f"has numba {info['numba']} (here {here['numba']})")
        if info["python"] != here["python"]:
            wrong.append(f"runs Python {info['python']} (here {here['python']})")
        if wrong:
            problems.append(f"{where} {' and '.join(wrong)}")
    return problems


def fix_hint(numba_version: str) -> str:
    return (
        "install this project in the Python of each worker and of the scheduler (`pip install mac-lab`, or "
        f"`pip install -e CHECKOUT`; the workers with numba=={numba_version}) and restart them, or pass "
        "--ship-package to upload this checkout's mac_core to them"
    )


def _stamp_sources(stamps: dict) -> int:
    """On a worker: give the shipped mac_core's .py files the modification times they have here (numba's
    cache of the compiled kernels, shipped beside them, is valid only for sources of the same stamp).
    Self-contained, run through `_portable`; returns how many files it stamped."""
    import importlib.util
    import os

    spec = importlib.util.find_spec("mac_core")  # found, not imported: nothing is compiled yet
    root = os.path.dirname(spec.origin)
    n = 0
    for rel, mtime in stamps.items():
        full = os.path.join(root, *rel.split("/"))
        if os.path.isfile(full):
            os.utime(full, ns=(mtime, mtime))
            n += 1
    return n


def ship(client) -> None:
    """Upload this checkout's mac_core to the scheduler and every worker (a Dask `UploadDirectory` plugin:
    the scheduler and each worker's nanny unpack it and put it first on their path, and each nanny restarts
    its worker), with numba's cache of its compiled code, then wait for the workers to return. (A worker
    that joins later compiles on its first run.)"""
    import shutil
    import tempfile

    from distributed.diagnostics.plugin import UploadDirectory

    import mac_core

    n = len(client.scheduler_info()["workers"])
    src = os.path.dirname(os.path.abspath(mac_core.__file__))
    stamps = {}
    for folder, subfolders, files in os.walk(src):
        subfolders[:] = [d for d in subfolders if d != "__pycache__"]
        for name in files:
            if name.endswith(".py"):
                full = os.path.join(folder, name)
                stamps[os.path.relpath(full, src).replace(os.sep, "/")] = os.stat(full).st_mtime_ns
    with tempfile.TemporaryDirectory() as tmp:
        root = os.path.join(tmp, "mac-lab-package")
        shutil.copytree(src, os.path.join(root, "mac_core"), ignore=shutil.ignore_patterns("*.pyc"))
        client.register_plugin(UploadDirectory(root, update_path=True, restart_workers=True, mode="all"))
    client.wait_for_workers(n, timeout=60)
    client.run(_portable(_stamp_sources), stamps)


@contextmanager
def connect(address: str, ship_package: bool = False, timeout: float = CONNECT_SECONDS):
    """A `distributed.Client` to the scheduler at `address` whose workers are checked (`worker_problems`;
    with `ship_package`, this checkout is uploaded first where they differ). Raises `SweepError` naming
    the address when the scheduler does not answer within `timeout` s, has no worker, or a worker differs."""
    from distributed import Client

    from mac_core.experiments.sweep import SweepError

    try:
        client = Client(address, timeout=f"{timeout}s")
    except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a malformed address, ...
        reason = " ".join(str(e).split())[:200] or type(e).__name__
        raise SweepError(
            "scheduler",
            f"{address}: no Dask scheduler answered within {timeout:g} s ({reason}); "
            "start one there with `dask scheduler`, or check the address and port",
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise SweepError(
                "scheduler", f"{address}: the scheduler has no workers; start some with `dask worker {address}`"
            ) from None
        problems = worker_problems(client)
        if problems and ship_package:
            ship(client)
            problems = worker_problems(client)
            if problems:
                problems[0] += " even after --ship-package (workers started with --no-nanny cannot take it)"
        if problems:
            more = f" (and {len(problems) - 1} more workers)" if len(problems) > 1 else ""
            raise SweepError(
                "scheduler", f"{address}: {problems[0]}{more}; nothing was submitted. Fix: {fix_hint(probe()['numba'])}"
            )
        yield client
    finally:
        client.close()
