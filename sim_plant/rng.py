"""Deterministic noise source kept in a plain uint64 array (splitmix64).

Kept in the plant's own state rather than numba's global generator so a run
is bit-identical for a seed whichever thread runs it.
"""
import math

import numpy as np
from hal.kernel_jit import kernel_jit


_GOLDEN = 0x9E3779B97F4A7C15
_U64 = (1 << 64) - 1


def new_rng(seed):
    """A generator state array for an integer seed in [0, 2**64).

    seed * golden + 1 wrapped to 64 bits, in exact Python integers (no numpy
    overflow warning; the same state numpy's uint64 wrap-around gave)."""
    seed = int(seed)
    if not 0 <= seed <= _U64:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return np.array([(seed * _GOLDEN + 1) & _U64], dtype=np.uint64)


@kernel_jit
def next_u64(state):
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@kernel_jit
def uniform(state):
    """Uniform in (0, 1)."""
    return ((next_u64(state) >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@kernel_jit
def gaussian(state):
    """Standard normal sample (Box-Muller, one of the pair)."""
    u1 = uniform(state)
    u2 = uniform(state)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel_jit
def gaussian_pair(state):
    """Two independent standard normal samples from one Box-Muller draw (half the
    cost of two gaussian() calls: one log, one sqrt)."""
    u1 = uniform(state)
    u2 = uniform(state)
    r = math.sqrt(-2.0 * math.log(u1))
    a = 2.0 * math.pi * u2
    return r * math.cos(a), r * math.sin(a)
