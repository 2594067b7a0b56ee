"""The simulated stage as compiled kernels over plain arrays.

A stage is the tuple of arrays made by ``sim_plant.build.build_stage``:
    x       float64[N_STATE]     state (sim_plant.layout)
    p       float64[N_PARAM]     parameters (sim_plant.layout)
    clock   float64[4]           (t, step h, steps taken, magnetics once per step: 0/1)
    events  float64[n, 4]        scenario table (sim_plant.scenario)
    cursor  int64[1]             events applied so far
    rng     uint64[1]            noise generator state
    work    float64[5, N_STATE]  RK4 scratch
    q       float64[9, 5]        generalised-force scratch (sim_plant.dynamics)
The stage integrates with a fixed step; ``advance`` takes it to any later time,
so a caller can drive it in lockstep or by the wall clock alike.
"""
import numpy as np

from hal.kernel_jit import inlined_kernel_jit, kernel_jit
from sim_plant.integrator import rk4_step
from sim_plant.layout import (
    CUR,
    N_COIL,
    N_SENSOR,
    P_COIL_OPEN_END,
    P_CURMON_GAIN,
    P_CURMON_NOISE,
    P_SENSOR_FAULT,
    P_SENSOR_FEND,
    P_SENSOR_FVAL,
    P_SENSOR_GAIN,
    P_SENSOR_GAP0,
    P_SENSOR_HELD,
    P_SENSOR_NOISE,
    P_SENSOR_OFFSET,
    P_SENSOR_RANGE,
    SENS,
    VEL,
)
from sim_plant.rng import gaussian, gaussian_pair
from sim_plant.scenario import apply_due_events

# columns of the truth record
N_TRUTH = 15   # pose (5), pose rates (5), coil currents (5)
if N_SENSOR != N_COIL:                  # read_sensors pairs gap sensor j with current monitor j
    raise ImportError("read_sensors pairs gap sensor j with current monitor j")


@inlined_kernel_jit
def advance(x, p, clock, events, cursor, work, q, amp_in, t_target):
    """Integrate in fixed steps until the next step would pass t_target.

    The amplifier inputs amp_in (V) are held over the interval; the plant lags
    t_target by less than one step, which carries into the next call."""
    h = clock[1]
    n = clock[2]
    while (n + 1.0) * h <= t_target + 1e-3 * h:
        t = n * h
        apply_due_events(events, cursor, p, t)
        rk4_step(x, p, t, h, amp_in, work, q, clock[3] != 0.0)
        for ch in range(N_COIL):                   # an open coil carries no current
            if t < p[P_COIL_OPEN_END + ch]:
                x[CUR + ch] = 0.0
        n += 1.0
    clock[2] = n
    clock[0] = n * h


@kernel_jit
def read_sensors(x, p, rng, t, volts):
    """Sensor output voltages at time t: five gap sensors (paper 001 §3: 0-2 mm
    -> 0-2 V, saturating outside the range, with noise, calibration offset and any
    injected fault), then one current monitor per coil.  Gap sensor j and current
    monitor j take their two normal draws together, gap first (sim_plant.rng)."""
    gain, gap0, span, noise = p[P_SENSOR_GAIN], p[P_SENSOR_GAP0], p[P_SENSOR_RANGE], p[P_SENSOR_NOISE]
    for j in range(N_SENSOR):
        n_gap, n_cur = gaussian_pair(rng)
        volts[N_SENSOR + j] = p[P_CURMON_GAIN] * (x[CUR + j] + p[P_CURMON_NOISE] * n_cur)
        fault = int(p[P_SENSOR_FAULT + j]) if t < p[P_SENSOR_FEND + j] else 0
        extra = p[P_SENSOR_FVAL + j] if fault == 3 else 0.0
        gap = gap0 + x[SENS + j] + p[P_SENSOR_OFFSET + j] + noise * n_gap
        if extra > 0.0:
            gap += extra * gaussian(rng)
        if gap < 0.0:
            gap = 0.0
        elif gap > span:
            gap = span
        v = gain * gap
        if fault == 1:                             # stuck: holds what it read when the fault began
            if p[P_SENSOR_HELD + j] != p[P_SENSOR_HELD + j]:
                p[P_SENSOR_HELD + j] = v
            v = p[P_SENSOR_HELD + j]
        else:
            p[P_SENSOR_HELD + j] = np.nan
        if fault == 2:                             # dropout: the signal is gone
            v = 0.0
        volts[j] = v


@kernel_jit
def truth(x, out):
    """True pose, pose rates and coil currents into out[0:15]."""
    for i in range(5):
        out[i] = x[i]
        out[5 + i] = x[VEL + i]
        out[10 + i] = x[CUR + i]
