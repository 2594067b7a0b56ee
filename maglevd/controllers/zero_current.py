"""`controller.type: none` — all amplifier inputs at 0 V (open loop)."""
from numba import njit

from maglevd.controllers.layout import ArrayLayout

GAINS = ArrayLayout([("dt", 1)])
STATE = ArrayLayout([("unused", 1)])
LOGGED_STATE = False          # nothing worth a /maglev/controller channel


@njit(cache=True, nogil=True)
def step(t, pose, coil_currents, gains, state, amp_volts):
    for k in range(amp_volts.shape[0]):
        amp_volts[k] = 0.0


def fill_gains(config, gains):
    pass
