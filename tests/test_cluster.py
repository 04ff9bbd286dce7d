"""Sweeps on a Dask cluster started in its own process, as `dask scheduler` / `dask worker` would be: an
address where nobody listens, workers that cannot import mac_core (told which and how to fix it, or
given the package with --ship-package), and a worker killed in the middle of a run (the run is retried)."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from mac_core.experiments import sweep
from mac_core.experiments.cluster import CONNECT_SECONDS, connect

distributed = pytest.importorskip("distributed")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULT_COLUMNS = [c for c in sweep.COLUMNS if c != "wall_time"]


def _same(rows):
    return sorted(tuple(r[c] for c in RESULT_COLUMNS) for r in rows)


class Cluster:
    """`dask scheduler` and `dask worker` (with its nanny), each its own process as a user starts them; with
    `with_package` both have mac_core on their path, else neither can import it."""

    def __init__(self, tmp_path, workers: int, with_package: bool):
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        if with_package:
            env["PYTHONPATH"] = ROOT
        self.log_path = tmp_path / "cluster.log"
        self.log = open(self.log_path, "w")  # noqa: SIM115 - closed in stop()
        info = tmp_path / "scheduler.json"
        dask = [sys.executable, "-m", "dask"]
        kw = dict(cwd=tmp_path, env=env, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        # cwd is not the checkout: without PYTHONPATH nothing there can import mac_core
        self.procs = [
            subprocess.Popen(
                [
                    *dask,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--dashboard-address",
                    ":0",
                    "--scheduler-file",
                    str(info),
                ],
                **kw,
            )
        ]
        t0 = time.monotonic()
        while not info.exists() or not info.read_text().strip().endswith("}"):
            assert time.monotonic() - t0 < 120 and self.procs[0].poll() is None, self.log_path.read_text()
            time.sleep(0.2)
        self.address = json.loads(info.read_text())["address"]
        self.procs.append(
            subprocess.Popen(
                [
                    *dask,
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    str(workers),
                    "--dashboard-address",
                    ":0",
                    "--host",
                    "127.0.0.1",
                ],
                **kw,
            )
        )
        with distributed.Client(self.address, set_as_default=False) as c:
            c.wait_for_workers(workers, timeout=120)

    def stop(self):
        if self.log.closed:
            return
        for proc in reversed(self.procs):
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        self.log.close()


@pytest.fixture
def cluster_factory(tmp_path):
    started = []

    def start(workers=1, with_package=True):
        started.append(Cluster(tmp_path, workers, with_package))
        return started[-1]

    yield start
    for c in started:
        c.stop()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_address_where_nobody_listens_fails_within_ten_seconds_naming_it():
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises(sweep.SweepError) as err:
        with connect(address):
            pass
    assert time.monotonic() - t0 < 10
    assert err.value.option == "scheduler" and str(err.value).startswith(f"{address}: no Dask scheduler answered")
    assert f"within {CONNECT_SECONDS:g} s" in str(err.value)


@pytest.mark.slow
def test_workers_without_the_package_are_named_and_told_how_to_fix_it(tmp_path, cluster_factory):
    cluster = cluster_factory(workers=1, with_package=False)  # the worker and the scheduler lack it
    runs = sweep.expand({"map": ["paper-6x6"], "budget": [4000], "method": ["mac"]}, [0])
    with pytest.raises(sweep.SweepError) as err:
        sweep.run_sweep(runs, str(tmp_path / "s"), scheduler=cluster.address, progress=False)
    msg = str(err.value)
    assert msg.startswith(f"{cluster.address}: worker tcp://127.0.0.1:")
    assert "cannot import mac_core (ModuleNotFoundError: No module named 'mac_core') (and 1 more" in msg
    assert "pip install mac-lab" in msg and "--ship-package" in msg and "nothing was submitted" in msg
    assert sweep.read_rows(str(tmp_path / "s" / "sweep.csv")) == []


@pytest.mark.slow
def test_ship_package_uploads_the_checkout_and_the_rows_are_the_local_ones(tmp_path, cluster_factory):
    cluster = cluster_factory(workers=1, with_package=False)
    runs = sweep.expand({"map": ["paper-6x6"], "budget": [4000], "method": ["mac", "vanilla"]}, [0])
    local = sweep.run_sweep(runs, str(tmp_path / "local"), workers=1, progress=False)
    remote = sweep.run_sweep(runs, str(tmp_path / "s"), scheduler=cluster.address, progress=False, ship_package=True)
    assert _same(remote) == _same(local)
    assert all(r["stop_reason"] == "" for r in remote)


@pytest.mark.slow
def test_a_worker_killed_mid_run_gets_its_run_retried(tmp_path, cluster_factory):
    cluster = cluster_factory(workers=2, with_package=True)
    runs = sweep.expand({"map": ["paper-6x6"], "budget": [2_000_000], "method": ["mac", "vanilla"]}, [0, 1])
    local = sweep.run_sweep(runs, str(tmp_path / "local"), workers=1, progress=False)
    result = {}

    def remote():
        try:
            result["rows"] = sweep.run_sweep(runs, str(tmp_path / "s"), scheduler=cluster.address, progress=False)
        except BaseException as e:  # noqa: BLE001 - reported by the assertion below
            result["error"] = e

    thread = threading.Thread(target=remote)
    thread.start()
    with distributed.Client(cluster.address, set_as_default=False) as watcher:
        deadline = time.monotonic() + 300
        busy = []
        while not busy and time.monotonic() < deadline:
            busy = [w for w, keys in watcher.processing().items() if keys]
            time.sleep(0.05)
        assert busy, "no worker ever got a run"
        pids = watcher.run(os.getpid)
        os.kill(pids[busy[0]], signal.SIGKILL)
        thread.join(timeout=600)
    assert not thread.is_alive() and "error" not in result, result.get("error")
    assert _same(result["rows"]) == _same(local)
    assert all(r["stop_reason"] == "" for r in result["rows"])
    cluster.stop()
    assert "Restarting worker" in cluster.log_path.read_text()  # it died with its run; none was lost
