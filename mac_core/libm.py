"""Compiled code's C math functions bound to the C library's default versions (`bind_c_math`)."""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import sys

import llvmlite.binding as ll
from numba import _helperlib
from numba.core import externals, intrinsics
from numba.core.registry import cpu_target

CORES = ("exp",)
"""Functions bound to glibc's core without its errno wrapper (`__exp_finite`, the same code that wrapper
calls): the kernel's softmax calls exp ~3 times a sample."""


@functools.cache
def _libm_functions() -> dict[str, int]:
    """{name: address} of the C library's math functions numba's compiled code may call: the default
    versions, and for `CORES` the unwrapped core where glibc has one (Linux; else {})."""
    if not sys.platform.startswith("linux"):
        return {}
    try:
        libc, libm = ctypes.CDLL(None), ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    except OSError:
        return {}
    found = {name: getattr(libm, name, None) for name in sorted(intrinsics.INTR_MATH)}
    out = {name: ctypes.cast(fn, ctypes.c_void_p).value for name, fn in found.items() if fn is not None}
    dlvsym = getattr(libc, "dlvsym", None)
    if dlvsym is not None:
        dlvsym.restype, dlvsym.argtypes = ctypes.c_void_p, (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)
        for name in CORES:  # glibc 2.15-2.30 exported them; later ones keep them for old binaries
            core = dlvsym(libm._handle, f"__{name}_finite".encode(), b"GLIBC_2.15")
            if core and name in out:
                out[name] = core
    return out


def _bind(addresses: dict[str, int]) -> None:
    for name, addr in addresses.items():
        ll.add_symbol(name, addr)


@functools.cache
def bind_c_math() -> tuple[str, ...]:
    """Bind compiled code's C math functions (`exp`, `log`, `pow`, ...) to the C library's default versions,
    the ones Python's `math` calls; returns the names bound (the first call binds, later ones only return).

    Same bits, less work: numba binds them through its helper library, which was linked against an old glibc,
    so each `exp` took a jump through that library into glibc's compatibility wrapper, which sets errno
    around the same core; `exp` is now that core itself (`CORES`), ~7% of the kernel's time
    (docs/design.md §8). Linux only (elsewhere numba's binding stays). The modules with compiled code call it at import, before any of it is loaded: a function is
    bound when its machine code is loaded."""
    externals.c_math_functions.install(cpu_target.target_context)  # numba's binding first, then ours over it
    _bind(_libm_functions())
    return tuple(_libm_functions())


@contextlib.contextmanager
def numba_binding():
    """Compiled code loaded inside this block binds numba's own C math functions (as without `bind_c_math`):
    for timing an old version of the code as it ran (`bench.train_comparison`)."""
    names = bind_c_math()
    _bind({name: _helperlib.c_helpers[name] for name in names})
    try:
        yield
    finally:
        _bind(_libm_functions())
