"""The compile options of the plant's hot kernels (dynamics, magnetics, RK4):
hal.kernel_jit's, and fastmath.

fastmath lets LLVM contract multiply-adds, reassociate sums and use
approximate reciprocals and library functions: the derivative is about 18 %
faster (scripts/bench_campaign.py prints the accuracy against a 4-substep
reference).  'nnan' and 'ninf' stay off: the parameter table uses inf for
"never" (fault end times) and NaN as a marker.  The controllers are not
compiled this way: `maglevd replay --verify` re-runs them bit for bit.
"""
from numba import njit

from hal.kernel_jit import KERNEL_OPTIONS

FASTMATH = {"contract", "arcp", "nsz", "reassoc", "afn"}

plant_jit = njit(**KERNEL_OPTIONS, fastmath=FASTMATH)
