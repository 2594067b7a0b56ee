"""Waking a Python thread from the loop without the GIL: an eventfd write.

The telemetry publisher sleeps on an eventfd; the loop writes to it every
N-th sample (the telemetry decimation), one write(2) of 8 bytes (~1 us at
1 kHz), so the publisher sends a sample within microseconds of the loop
publishing it instead of polling.  write is declared to numba by symbol
name, so the loop stays cacheable.
"""
from numba import types

from hal.kernel_jit import kernel_jit

# ssize_t write(int fd, const void *buf, size_t n); fd passed as intp (ABI-compatible on 64-bit targets)
_write = types.ExternalFunction("write", types.intp(types.intp, types.intp, types.intp))


@kernel_jit
def notify(fd, one):
    """Add 1 to eventfd fd; one: an int64[1] array holding 1."""
    _write(fd, one.ctypes.data, 8)
