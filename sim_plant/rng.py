"""Deterministic noise source kept in a plain uint64 array (splitmix64).

Kept in the plant's own state rather than numba's global generator so a run
is bit-identical for a seed whichever thread runs it.  Normal samples come
from Marsaglia and Tsang's ziggurat (J. Stat. Softw. 5(8), 2000), 128 layers:
one 64-bit draw and a table lookup for 98.8 % of samples, against a log, a
square root and a sine or cosine for Box-Muller (ten per sample made 15 % of a
simulated cycle).  The layer index and the sample's value come from separate
bits of the draw (Doornik 2005: the original reused the same bits for both).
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


ZIGGURAT_R = 3.442619855899        # start of the tail (128 layers)
ZIGGURAT_V = 9.91256303526217e-3   # area of each layer


def _ziggurat_tables():
    """k (acceptance thresholds on |j|, j a signed 32-bit integer), w (value per
    unit of j) and f (density at the layers' edges), Marsaglia and Tsang's zigset."""
    m1 = 2147483648.0
    k, w, f = np.zeros(128, np.int64), np.zeros(128), np.zeros(128)
    dn = tn = ZIGGURAT_R
    q = ZIGGURAT_V / math.exp(-0.5 * dn * dn)
    k[0], k[1] = int(dn / q * m1), 0
    w[0], w[127] = q / m1, dn / m1
    f[0], f[127] = 1.0, math.exp(-0.5 * dn * dn)
    for i in range(126, 0, -1):
        dn = math.sqrt(-2.0 * math.log(ZIGGURAT_V / dn + math.exp(-0.5 * dn * dn)))
        k[i + 1] = int(dn / tn * m1)
        tn = dn
        f[i] = math.exp(-0.5 * dn * dn)
        w[i] = dn / m1
    return k, w, f


ZIGGURAT_K, ZIGGURAT_W, ZIGGURAT_F = _ziggurat_tables()


@kernel_jit
def gaussian(state):
    """Standard normal sample (ziggurat: Marsaglia and Tsang's RNOR and nfix)."""
    k, w, f = ZIGGURAT_K, ZIGGURAT_W, ZIGGURAT_F
    while True:
        u = next_u64(state)
        iz = int(u & np.uint64(127))
        j = np.int64(np.int32(np.uint32(u >> np.uint64(32))))     # signed 32 bits, apart from the index's
        if abs(j) < k[iz]:
            return j * w[iz]                          # inside the layer's rectangle: the common case
        x = j * w[iz]
        if iz == 0:                                   # the tail beyond R (Marsaglia 1964)
            while True:
                xt = -math.log(uniform(state)) / ZIGGURAT_R
                y = -math.log(uniform(state))
                if y + y >= xt * xt:
                    break
            return ZIGGURAT_R + xt if j > 0 else -ZIGGURAT_R - xt
        if f[iz] + uniform(state) * (f[iz - 1] - f[iz]) < math.exp(-0.5 * x * x):
            return x                                  # under the density in the layer's wedge


@kernel_jit
def gaussian_pair(state):
    """Two independent standard normal samples, in draw order (one sensor channel
    and its current monitor: sim_plant.stage.read_sensors)."""
    return gaussian(state), gaussian(state)
