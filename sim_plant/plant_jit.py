"""The compile options of the plant's hot kernels (dynamics, magnetics, RK4):
hal.kernel_jit's, and fastmath; inlined_plant_jit also inlines.

fastmath lets LLVM contract multiply-adds and use approximate reciprocals
and library functions: the derivative is about 18 % faster
(scripts/bench_campaign.py prints the accuracy against a 4-substep
reference).  'nnan' and 'ninf' stay off: the parameter table uses inf for
"never" (fault end times) and NaN as a marker.  'reassoc' stays off too: with
it the same run differed in the last bit between a process that had just
compiled the kernels and one that loaded them from the cache (and in 5 of the
robustness campaign's 500 runs, in their figures at rest), so a campaign row
was not what `maglevd campaign rerun` gave; without it the two agree
(tests/test_kernel_determinism.py) and the simulation is as fast (49.1x
against 49.7x real time, side by side).  The controllers are not compiled
this way: `maglevd replay --verify` re-runs them bit for bit.
"""
from numba import njit

from hal.kernel_jit import INLINE_OPTIONS, KERNEL_OPTIONS

FASTMATH = {"contract", "arcp", "nsz", "afn"}

plant_jit = njit(**KERNEL_OPTIONS, fastmath=FASTMATH)

# the integrator's own callees (rates, four times a step, and the forces) are
# inlined into it: hal.kernel_jit says why, and why only between plant kernels
inlined_plant_jit = njit(**INLINE_OPTIONS, fastmath=FASTMATH)
