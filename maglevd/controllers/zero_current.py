"""`controller.type: none` — all amplifier inputs at 0 V (open loop)."""
import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def step(pose, coil_currents, gains, state, dt, amp_volts):
    for k in range(amp_volts.shape[0]):
        amp_volts[k] = 0.0


def make_arrays(config):
    """(gains, state) arrays for this controller: none needed."""
    return np.zeros(1), np.zeros(1)
