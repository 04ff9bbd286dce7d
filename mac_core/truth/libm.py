"""The `exp` of compiled code bound to glibc's core itself (`bind_c_math`): same bits, less work."""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import sys

import llvmlite.binding as ll
from numba.core import externals
from numba.core.registry import cpu_target


@functools.cache
def _exp_address() -> int | None:
    """The address of glibc's exp core, `__exp_finite` (glibc 2.15-2.30 exported it; later ones keep it for
    old binaries), else of libm's default `exp`; None off Linux or without libm."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc, libm = ctypes.CDLL(None), ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    except OSError:
        return None
    dlvsym = getattr(libc, "dlvsym", None)
    if dlvsym is not None:
        dlvsym.restype, dlvsym.argtypes = ctypes.c_void_p, (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)
        core = dlvsym(libm._handle, b"__exp_finite", b"GLIBC_2.15")
        if core:
            return core
    return ctypes.cast(libm.exp, ctypes.c_void_p).value


@functools.cache
def bind_c_math() -> tuple[str, ...]:
    """Bind compiled code's `exp` to glibc's core; returns the names bound, () where numba's binding stays
    (the first call binds, later ones only return).

    numba binds C math through its helper library, which was linked against an old glibc, so each `exp` would go
    through that library's jump table into glibc's compatibility wrapper, which only sets errno around the
    same core: ~9% of the kernel's time, whose softmax calls `exp` about three times a sample
    (docs/design.md §8). The bits are those of Python's `math.exp` (`tests/test_kernels.py`). The modules
    with compiled code call this at import, before any of it is loaded: a function is bound when its machine
    code is loaded."""
    addr = _exp_address()
    if addr is None:
        return ()
    externals.c_math_functions.install(cpu_target.target_context)  # numba's binding first, then ours over it
    ll.add_symbol("exp", addr)
    return ("exp",)
