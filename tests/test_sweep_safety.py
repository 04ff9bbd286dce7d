"""Sweeps that lose no row: a crash mid-write, Ctrl-C, two sweeps into one folder, a run that raises.

Each dangerous moment is produced for real in a subprocess (SIGKILL in the middle of a row's write, SIGINT
while the workers run, a second sweep while the first holds the folder) and the rows are compared with
those of a sweep that was not interrupted.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from mac_core.experiments import sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = {"map": ["paper-6x6"], "budget": [4000], "method": ["mac", "vanilla"]}
RESULT_COLUMNS = [c for c in sweep.COLUMNS if c != "wall_time"]


def _same(rows):
    return sorted(tuple(r[c] for c in RESULT_COLUMNS) for r in rows)


def _cli(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "mac_core", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def _wait_for(check, timeout, what):
    t0 = time.monotonic()
    while not check():
        if time.monotonic() - t0 > timeout:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.1)


def test_repair_sets_aside_a_cut_line_and_a_short_row(tmp_path):
    path = tmp_path / "sweep.csv"
    whole = ",".join(["x"] * len(sweep.COLUMNS))
    path.write_bytes(
        (",".join(sweep.COLUMNS) + "\r\n" + whole + "\r\n" + "a,b\r\n" + whole + "\r\n" + "paper-6x6,23").encode()
    )
    note = sweep.repair(str(path))
    assert "set aside in" in note and "sweep.csv.torn" in note
    assert path.read_text().splitlines() == [",".join(sweep.COLUMNS), whole, whole]
    assert (tmp_path / "sweep.csv.torn").read_text().splitlines() == ["a,b", "paper-6x6,23"]
    assert sweep.repair(str(path)) == ""  # whole now
    assert len(sweep.read_rows(str(path))) == 2


KILL_MID_WRITE = """
import os, signal, sys
from mac_core.experiments import sweep

real_write, rows = os.write, []

def write(fd, data):  # the third row: half of it reaches the file, then the process dies
    if data.startswith(b"paper-6x6"):
        rows.append(data)
        if len(rows) == 3:
            real_write(fd, data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
    return real_write(fd, data)

os.write = write
runs = sweep.expand({TINY!r}, [0, 1, 2])
sweep.run_sweep(runs, sys.argv[1], workers=1, progress=False)
"""


def test_a_sweep_killed_mid_write_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path):
    runs = sweep.expand(TINY, [0, 1, 2])
    reference = sweep.run_sweep(runs, str(tmp_path / "ref"), workers=1, progress=False)
    out = tmp_path / "killed"
    code = KILL_MID_WRITE.replace("{TINY!r}", repr(TINY))
    done = subprocess.run([sys.executable, "-c", code, str(out)], cwd=ROOT, capture_output=True, timeout=600)
    assert done.returncode == -signal.SIGKILL, done.stderr
    text = (out / "sweep.csv").read_text()
    assert len(text.splitlines()) == 4 and not text.endswith("\n")  # header, two rows, half a row
    cut = text.splitlines()[-1]
    resumed = sweep.run_sweep(runs, str(out), workers=1, progress=False)
    assert _same(resumed) == _same(reference)
    assert _same(sweep.read_rows(str(out / "sweep.csv"))) == _same(reference)
    assert (out / "sweep.csv.torn").read_text() == cut + "\n"  # the cut line is kept aside, not lost


def test_a_run_that_raises_gets_its_row_and_the_sweep_goes_on(tmp_path, monkeypatch):
    runs = sweep.expand({**TINY, "method": ["mac"]}, [0, 1, 2])
    real = sweep.run_one

    def run_one(run):
        if run["config"]["seeds"] == [1]:
            raise MemoryError("no room for the records")
        return real(run)

    monkeypatch.setattr(sweep, "run_one", run_one)
    rows = sweep.run_sweep(runs, str(tmp_path), workers=1, progress=False)
    by_seed = {r["seed"]: r for r in rows}
    assert by_seed["1"]["stop_reason"] == "error: MemoryError: no room for the records"
    assert by_seed["1"]["final_j_ratio"] == "" and by_seed["1"]["map"] == "paper-6x6"
    assert by_seed["0"]["stop_reason"] == "" and float(by_seed["2"]["final_j_ratio"]) > 0
    assert len(sweep.read_rows(str(tmp_path / "sweep.csv"))) == 3


def _children(pid):
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    if int(fh.read().rpartition(")")[2].split()[1]) == pid:
                        kids.append(int(entry))
            except OSError:
                pass
    return kids


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rpartition(")")[2].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_keeps_the_rows_and_says_how_to_resume(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", "--map", "paper-6x6", "--method", "mac", "vanilla", "--seeds", "0", "1", "2", "3"]
    args += ["--out", str(out), "--workers", "2", "--no-progress"]
    first = _cli(*args, "--budget", "4000")  # 8 short runs done before
    assert first.wait(timeout=300) == 0, first.stderr.read()
    proc = _cli(*args, "--budget", "4000", "900000000")  # and 8 runs of minutes each
    try:
        _wait_for(lambda: len(_children(proc.pid)) >= 2, 300, "the worker processes")
        time.sleep(3)  # the workers are in the middle of their runs
        workers = _children(proc.pid)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)  # a run of 900,000,000 samples takes far longer
        stopped_in = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "interrupted:" in lines[0] and "run the same command again to resume" in lines[0]
    assert "8 of 16 runs of this sweep done" in lines[0], lines[0]
    assert len(sweep.read_rows(str(out / "sweep.csv"))) == 8  # the finished rows are kept
    assert stopped_in < 20
    assert workers and not [p for p in workers if _alive(p)]  # the worker processes were stopped


@pytest.mark.slow
def test_a_second_sweep_into_a_busy_folder_is_refused_and_a_dead_ones_lock_does_not_block(tmp_path):
    out = tmp_path / "s"
    first = _cli(
        "sweep",
        "--map",
        "paper-6x6",
        "--method",
        "mac",
        "--seeds",
        "0",
        "--budget",
        "900000000",
        "--out",
        str(out),
        "--workers",
        "1",
        "--no-progress",
        start_new_session=True,
    )
    try:
        lock = out / "sweep.csv.lock"
        _wait_for(lambda: lock.exists() and f"pid {first.pid} " in lock.read_text(), 120, "the first sweep's lock")
        second = _cli("sweep", "--map", "paper-6x6", "--seeds", "0", "--budget", "4000", "--out", str(out))
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2 and "Traceback" not in err
        assert err.count("\n") == 1 and "--out" in err and "another sweep is writing there" in err
        assert f"pid {first.pid} on" in err and "--budget 900000000" in err
        assert sweep.read_rows(str(out / "sweep.csv")) == []  # the refused sweep ran nothing
    finally:
        os.killpg(first.pid, signal.SIGKILL)  # a dead sweep: its lock file stays behind
        first.communicate()
    assert lock.exists()
    third = _cli("sweep", "--map", "paper-6x6", "--seeds", "0", "--budget", "4000", "--out", str(out), "--workers", "1")
    _, err = third.communicate(timeout=300)
    assert third.returncode == 0, err
    assert len(sweep.read_rows(str(out / "sweep.csv"))) == 2


def test_sweeps_one_after_another_on_one_pool_share_a_folder(tmp_path):
    # the pool's processes are forked while the first sweep holds the folder: they must not keep it held
    with sweep.local_pool(2) as pool:
        first = sweep.run_sweep(sweep.expand(TINY, [0]), str(tmp_path), pool=pool, progress=False)
        second = sweep.run_sweep(sweep.expand(TINY, [1]), str(tmp_path), pool=pool, progress=False)
    assert len(first) == len(second) == 2 and len(sweep.read_rows(str(tmp_path / "sweep.csv"))) == 4


def test_rows_reach_the_disk_within_the_sync_interval(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(time.monotonic()) or real(fd))
    log = sweep._RowLog(str(tmp_path / "sweep.csv"))
    row = {c: "1" for c in sweep.COLUMNS}
    t0 = time.monotonic()
    log.append(row)  # synced at once: nothing was synced for SYNC_SECONDS
    log.append(row)  # the next one waits for the timer
    n = len(synced)
    _wait_for(lambda: len(synced) > n, 3 * sweep.SYNC_SECONDS + 5, "the timer's fsync")
    assert synced[-1] - t0 <= sweep.SYNC_SECONDS + 2
    log.close()
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 3


def test_read_rows_skips_a_line_without_every_column(tmp_path):
    path = tmp_path / "sweep.csv"
    path.write_text(",".join(sweep.COLUMNS) + "\n" + textwrap.dedent("a,b\n"))
    assert sweep.read_rows(str(path)) == []
