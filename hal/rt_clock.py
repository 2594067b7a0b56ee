"""CLOCK_MONOTONIC and absolute sleeps, callable from numba without the GIL.

libc's clock_gettime and clock_nanosleep through ctypes; numba compiles the
calls to direct C calls.  Times are int64 nanoseconds.  (Functions that call
ctypes pointers are not cacheable, so these compile once per process, during
the daemon's warm-up.)
"""
import ctypes
import ctypes.util

import numpy as np
from numba import njit

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1

_libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
_clock_gettime = _libc.clock_gettime
_clock_gettime.argtypes = (ctypes.c_int, ctypes.c_void_p)
_clock_gettime.restype = ctypes.c_int
_clock_nanosleep = _libc.clock_nanosleep
_clock_nanosleep.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
_clock_nanosleep.restype = ctypes.c_int


def timespec():
    """Scratch for the kernels below: int64[2] (seconds, nanoseconds)."""
    return np.zeros(2, dtype=np.int64)


@njit(nogil=True)
def monotonic_ns(ts):
    _clock_gettime(CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] * 1_000_000_000 + ts[1]


@njit(nogil=True)
def sleep_until_ns(ts, deadline_ns):
    """Sleep (absolute, CLOCK_MONOTONIC) until deadline_ns."""
    ts[0] = deadline_ns // 1_000_000_000
    ts[1] = deadline_ns % 1_000_000_000
    _clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ts.ctypes.data, 0)
