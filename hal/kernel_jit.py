"""The compile options of every kernel on the cycle's path (card, plant,
controllers, safety, the loop itself), in one place.

    @kernel_jit
    def step(...): ...

njit(cache=True, nogil=True) and numba's `_nrt=False`: no reference counting
of arrays.  With it on, every array a kernel passes to another kernel, every
slice and every field of a tuple of arrays is an atomic incref/decref pair that
LLVM cannot remove across calls; measured here, a call passing a tuple of 13
arrays down two levels costs 125 ns with it and nothing (inlined) without, and
the whole lockstep cycle ran 2.2x faster without it (scripts/bench_campaign.py).
The price: a kernel compiled so cannot allocate (np.zeros, array expressions)
or return an array; numba refuses to compile one that tries, so the rule the
hot path already followed (preallocated arrays only) is now enforced.  Arrays
passed in from Python are kept alive by their Python owners for the call, and
the loop's arrays by the daemon for the loop's life.  `_nrt` is numba's own
switch (its benchmarks use it) but not a documented option: if a numba release
drops it, KERNEL_OPTIONS is the one line to change.
"""
from numba import njit

KERNEL_OPTIONS = {"cache": True, "nogil": True, "_nrt": False}

kernel_jit = njit(**KERNEL_OPTIONS)
