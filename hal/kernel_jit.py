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

# The cycle's call chain (the card's read and write, the stage's advance, the
# safety step; maglevd.rt.cycle's own closures) is inlined where it is called,
# in numba's IR.  Numba passes every array as seven scalars, so a call taking
# the sim card's device (a tuple of 13 arrays) and the cycle's tuples copied
# ~200 words on the stack, at every level, every sample: a profile of the
# lockstep cycle (perf, with a map of the compiled functions) put 38 % of its
# time in that copying.  Inlined, the same code is 1.7x faster and bit-identical
# (scripts/bench_campaign.py; tests/test_kernel_determinism.py).  Inlining
# everything was tried too: it took over 10 minutes to compile.  A function
# compiled with other options (the plant's fastmath) must not be inlined into
# this one's callers: it would be compiled with the caller's options.
INLINE_OPTIONS = {**KERNEL_OPTIONS, "inline": "always"}

inlined_kernel_jit = njit(**INLINE_OPTIONS)
