"""Parking after a fault whose sensors and actuators are still trusted: instead
of 0 V at once (the carrier then falls onto a lateral stop from the operating
point, at ~10 mm/s: X is unstable, paper 000 §II), the controller keeps
running and steers the carrier onto its -X stop at `safety.park_speed`, then
the outputs go to 0 V.  The steering is a shift of the pose the controller
sees (it drives pose - shift to its reference), so it works for any
controller without knowing its gains.  Range, stuck and travel are held off
meanwhile (the stop lies beyond the travel limit and a lateral sensor reads
its rail there).  Sensor, coil and non-finite faults never park: 0 V at once.
"""
from hal.kernel_jit import kernel_jit
from maglevd.safety import faults
from maglevd.safety.monitor import (
    L_DT, L_PARK, L_PARK_MAX_S, L_PARK_SETTLE_N, L_PARK_SPEED, L_STOP_LATERAL, S_HOLDOFF, S_LATCH, S_PARK_LANDED,
    S_PARK_T0, S_PARKED,
)

LANDED_TOLERANCE = 20e-6        # m: the measured X within this of the stop is on it


@kernel_jit
def parks(code):
    """The faults after which the carrier is parked: the loop overran (a host
    stall) or the pose left its travel; every reading is still trusted."""
    return code == faults.OVERRUNS or code == faults.TRAVEL


@kernel_jit
def park_shift(lim, state, t):
    """The X (m) the controller is to bring the carrier to this sample: 0, or
    while parking a ramp from 0 to the -X stop at the park speed."""
    t0 = state[S_PARK_T0]
    if t0 < 0.0 or state[S_LATCH] == 0.0:
        return 0.0
    return -min(lim[L_PARK_SPEED] * (t - t0), lim[L_STOP_LATERAL])


@kernel_jit
def park_outputs(lim, state, x, t):
    """Called while a fault is latched: True while the controller's outputs are to
    be kept (parking), False once they must be the safe state."""
    if lim[L_PARK] == 0.0 or not parks(int(state[S_LATCH])) or state[S_PARKED] != 0.0:
        return False
    if state[S_PARK_T0] < 0.0:                       # the fault latched this sample: begin
        state[S_PARK_T0] = t
        state[S_PARK_LANDED] = 0.0
        state[S_HOLDOFF] = max(state[S_HOLDOFF], lim[L_PARK_MAX_S] / lim[L_DT])
    if x <= -lim[L_STOP_LATERAL] + LANDED_TOLERANCE:
        state[S_PARK_LANDED] += 1.0
    else:
        state[S_PARK_LANDED] = 0.0
    if state[S_PARK_LANDED] >= lim[L_PARK_SETTLE_N] or t - state[S_PARK_T0] > lim[L_PARK_MAX_S]:
        state[S_PARKED] = 1.0
        return False
    return True
