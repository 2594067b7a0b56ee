"""Pose rates from a second-order state-variable filter (a filtered derivative).

Why a filter and not an observer: it needs no plant model, so the adaptive
controller's estimates never feed their own errors back through the velocity,
and its phase lag is known in closed form: at f << f_n it is about
2 zeta f / f_n (16 degrees at 100 Hz for the default 500 Hz, zeta 0.7).
With 0.5 um rms sensor noise at 20 kHz a raw difference would carry ~14 mm/s
rms of noise; the filter cuts it by rolling off above f_n.  At 1 kHz the PID's
derivative term still drove the amplifiers into the clamp on noise alone
(6 V rms on IA); 500 Hz divides that by about three for the same transient.

    p'' = w^2 (y - p) - 2 zeta w p'     (semi-implicit Euler at the loop period)
"""
from hal.kernel_jit import kernel_jit


@kernel_jit
def velocity_step(y, w, zeta, dt, state, pos, vel, started):
    """Advance the five filters on pose y; their states are state[pos:pos+5]
    (filtered pose) and state[vel:vel+5] (rates)."""
    if not started:
        for i in range(5):
            state[pos + i] = y[i]
            state[vel + i] = 0.0
        return
    for i in range(5):
        acc = w * w * (y[i] - state[pos + i]) - 2.0 * zeta * w * state[vel + i]
        state[vel + i] += acc * dt
        state[pos + i] += state[vel + i] * dt
