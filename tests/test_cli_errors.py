"""Every bad invocation of the CLI (sweep, train, reproduce, study) stops with one line that names the option,
a non-zero exit and no traceback: an --out that is a file or cannot be written, a full disk, a --findings
file in a missing folder, a scheduler where nobody listens, bad values. Each is a real subprocess."""

import os
import re
import socket
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

FULL_DISK = """
import builtins, errno, os, sys

out = os.path.abspath(sys.argv[1])
real_open, real_write = builtins.open, os.write


def full(path):
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


def open_(file, mode="r", *args, **kw):  # a file opened for writing under the output folder: the disk is full
    if isinstance(file, (str, os.PathLike)) and os.path.abspath(file).startswith(out) and set(mode) & set("wax"):
        raise full(file)
    return real_open(file, mode, *args, **kw)


def write(fd, data):  # a sweep's row (its header goes through): the disk is full
    if fd > 2 and data.startswith(b"paper-"):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return real_write(fd, data)


builtins.open, os.write = open_, write
from mac_core.__main__ import main

sys.exit(main(sys.argv[2:]))
"""


PROGRESS = re.compile(r"\|\s*\d+/\d+ \[|\[[# ]{30}\]")
"""A progress bar's line (tqdm's for sweeps, the trainer's for train): output, not an error."""


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def places(tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder\n")
    if os.geteuid() == 0:  # root writes anywhere a mode allows nothing; sysfs refuses everyone
        locked = "/sys/kernel/mac-lab-out"
    else:
        (tmp_path / "locked").mkdir(mode=0o500)
        locked = str(tmp_path / "locked" / "out")
    return {"file": str(a_file), "locked": locked, "ok": str(tmp_path / "ok"), "tmp": tmp_path}


TINY_SWEEP = ["--map", "paper-6x6", "--method", "mac", "--seeds", "0", "--budget", "4000", "--workers", "1"]
TINY_TRAIN = ["--map", "paper-6x6", "--method", "mac", "--seeds", "0", "--budget", "1000", "--record-points", "20"]


def _cases(p):
    nobody = f"tcp://127.0.0.1:{_free_port()}"
    missing = str(p["tmp"] / "no-such-folder" / "findings.csv")
    return [
        # (argv, text the error line must hold, how to run it)
        (["sweep", *TINY_SWEEP, "--out", p["file"]], f"--out {p['file']}: is a file, not a folder", "cli"),
        (["sweep", *TINY_SWEEP, "--out", p["locked"]], f"--out {p['locked']}: cannot write there", "cli"),
        (["sweep", *TINY_SWEEP, "--out", p["ok"], "--scheduler", nobody], f"--scheduler {nobody}: no Dask", "cli"),
        (["sweep", *TINY_SWEEP, "--out", p["ok"] + "-w", "--workers", "0"], "--workers 0: must be 1 or more", "cli"),
        (["sweep", "--map", "nowhere", "--out", p["ok"]], "map: unknown preset 'nowhere'", "cli"),
        (["sweep", "--budget", "-5", "--out", p["ok"]], "budget: must be between", "cli"),
        (["sweep", "--lr", "abc", "--out", p["ok"]], "--lr: invalid float value: 'abc'", "cli"),
        (["sweep", *TINY_SWEEP, "--out", p["ok"] + "-full"], "No space left on device", "full"),
        (["sweep", "--map", "paper-6x6"], "the following arguments are required: --out", "cli"),
        (["train", *TINY_TRAIN, "--out", p["file"]], f"--out {p['file']}: is a file, not a folder", "cli"),
        (["train", *TINY_TRAIN, "--out", p["locked"]], f"--out {p['locked']}: cannot write there", "cli"),
        (["train", "--t-max", "3"], "t_max: must be a power of two", "cli"),
        (["train", *TINY_TRAIN, "--out", p["ok"] + "-train-full"], "No space left on device", "full"),
        (["reproduce", "fig1a", "--out", p["file"]], f"--out {p['file']}: is a file, not a folder", "cli"),
        (["reproduce", "fig1a", "--out", p["locked"]], f"--out {p['locked']}: cannot write there", "cli"),
        (["reproduce", "fig9"], "argument experiment: invalid choice: 'fig9'", "cli"),
        (["reproduce", "fig1a", "--budget", "5"], "budget: must be between 1,000", "cli"),
        (["study", "--quick", "--out", p["file"]], f"--out {p['file']}: is a file, not a folder", "cli"),
        (["study", "--quick", "--out", p["ok"] + "-st", "--findings", missing], "--findings", "cli"),
        (["study", "--quick", "--out", p["ok"] + "-st", "--png", p["file"]], f"--png {p['file']}: is a file", "cli"),
        (["study", "--quick", "--out", p["locked"]], f"--out {p['locked']}: cannot write there", "cli"),
        (["study", "--quick", "--out", p["ok"] + "-st", "--workers", "0"], "--workers 0: must be 1 or more", "cli"),
        (["study", "--rerun-headlines", "--out", p["ok"] + "-rh", "--findings", missing], "--findings", "cli"),
        (
            ["study", "--rerun-headlines", "--out", p["ok"] + "-rh", "--findings", p["ok"] + "-none.csv"],
            "no findings table there",
            "cli",
        ),
        (["study", "--rerun-headlines", "--out", p["file"]], f"--out {p['file']}: is a file, not a folder", "cli"),
        (
            ["study", "--quick", "--out", p["ok"] + "-sc", "--scheduler", nobody],
            f"--scheduler {nobody}: no Dask",
            "cli",
        ),
    ]


def _start(argv, how, p):
    if how == "full":
        cmd = [sys.executable, "-c", FULL_DISK, argv[argv.index("--out") + 1], *argv]
    else:
        cmd = [sys.executable, "-m", "mac_core", *argv]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_every_bad_invocation_is_one_line_naming_the_option(places):
    cases = _cases(places)
    assert len(cases) >= 15
    failures = []
    for i in range(0, len(cases), 4):  # a few at a time: each is a whole Python start
        batch = [(argv, want, _start(argv, how, places)) for argv, want, how in cases[i : i + 4]]
        for argv, want, proc in batch:
            _, err = proc.communicate(timeout=600)
            lines = [line for line in err.split("\n") if line.strip() and not PROGRESS.search(line)]
            errors = [line for line in lines if ": error: " in line]
            usage = [line for line in lines if line.startswith(("usage:", " "))]
            ok = proc.returncode not in (0, None) and "Traceback" not in err
            ok = ok and len(errors) == 1 and want in errors[0] and len(errors) + len(usage) == len(lines)
            if not ok:
                failures.append(f"{' '.join(argv)}\n  exit {proc.returncode}\n  {err}")
    assert not failures, "\n".join(failures)
    assert not os.path.exists(places["tmp"] / "no-such-folder")  # a missing folder is named, not made
