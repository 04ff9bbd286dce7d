"""What /proc says of a process (the load harness and the protocol students read the server's)."""

import pathlib


def proc_status(pid: int) -> dict[str, int]:
    """Threads and VmRSS (kB) of a process."""
    out = {}
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("Threads", "VmRSS"):
            out[key] = int(value.split()[0])
    return out
