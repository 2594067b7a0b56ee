"""CLOCK_MONOTONIC and absolute sleeps, callable from numba without the GIL.

libc's clock_gettime and clock_nanosleep, declared to numba as external C
functions by symbol name (resolved when the code is loaded, not baked in as
an address), so every kernel that calls them can be cached.  Times are int64
nanoseconds.
"""
import numpy as np
from numba import types

from hal.kernel_jit import kernel_jit

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1

# int clock_gettime(clockid_t, struct timespec *); int clock_nanosleep(clockid_t, int, const timespec *, timespec *)
_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))
_clock_nanosleep = types.ExternalFunction("clock_nanosleep", types.int32(types.int32, types.int32, types.intp,
                                                                         types.intp))


def timespec():
    """Scratch for the kernels below: int64[2] (seconds, nanoseconds)."""
    return np.zeros(2, dtype=np.int64)


@kernel_jit
def monotonic_ns(ts):
    _clock_gettime(CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] * 1_000_000_000 + ts[1]


@kernel_jit
def sleep_until_ns(ts, deadline_ns):
    """Sleep (absolute, CLOCK_MONOTONIC) until deadline_ns."""
    ts[0] = deadline_ns // 1_000_000_000
    ts[1] = deadline_ns % 1_000_000_000
    _clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ts.ctypes.data, 0)
