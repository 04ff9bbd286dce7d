"""The `exp` of compiled code bound to glibc's core itself (`bind_c_math`): same bits, less work."""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
import sys

import llvmlite.binding as ll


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
    if addr is None or not same_bits_as_math_exp(addr):
        return ()
    try:  # numba's own binding first, then ours over it; numba's internals may move: then its binding stays
        from numba.core import externals
        from numba.core.registry import cpu_target

        externals.c_math_functions.install(cpu_target.target_context)
    except (ImportError, AttributeError):
        return ()
    ll.add_symbol("exp", addr)
    return ("exp",)


def same_bits_as_math_exp(addr: int, n: int = 2_001) -> bool:
    """Does the C function at `addr` give Python's `math.exp` bit for bit, over the softmax's range and both
    ends (overflow to inf, underflow to 0)? Otherwise `bind_c_math` leaves numba's binding in place."""
    cexp = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)(addr)
    for i in range(n):
        x = -800.0 + 1600.0 * i / (n - 1) + 1e-3 * math.sin(i)  # not only round numbers
        try:
            want = math.exp(x)
        except OverflowError:
            want = math.inf
        if cexp(x) != want:
            return False
    return True
