"""Reference pose: fixed offsets, reached at a limited rate, plus an optional
excitation on one DOF.

A change of the offsets (a gains change, the daemon parking the carrier on a
stop) is followed at most `rate` per second per DOF (m/s, rad/s; 0: at once,
a step).  The first sample starts at the offsets on a DOF without a rate, and
at the measured pose on one with a rate (a soft start: a stage released away
from its setpoint, as from paper 000's Table II offsets, is brought there at
that rate instead of by a step the coils cannot follow with a payload on).

Excitation (for closed-loop frequency responses): kind 1 = logarithmic chirp
from f0 to f1 Hz over the duration (equal time per decade, so the low
frequencies get as many periods as the high ones), kind 2 = sine at f0;
dof 0..4, -1 = none.
"""
import math

from hal.kernel_jit import kernel_jit

EXC_DOF, EXC_KIND, EXC_AMP, EXC_F0, EXC_F1, EXC_START, EXC_DURATION = range(7)
CHIRP, SINE = 1, 2


@kernel_jit
def reference(t, ref0, exc, ref, rate, dt, started, pose):
    dof = int(exc[EXC_DOF])
    for i in range(5):
        if not started and rate[i] > 0.0 and dof < 0:
            ref[i] = pose[i]                    # the soft start
        elif not started or rate[i] <= 0.0 or dof >= 0:
            ref[i] = ref0[i]
        else:                                   # slew-rate limited towards the offsets
            step = ref0[i] - ref[i]
            lim = rate[i] * dt
            ref[i] += min(max(step, -lim), lim)
    if dof < 0:
        return
    tau = t - exc[EXC_START]
    if tau < 0.0 or tau > exc[EXC_DURATION]:
        return
    f0, f1 = exc[EXC_F0], exc[EXC_F1]
    if int(exc[EXC_KIND]) == CHIRP:
        rate = math.log(f1 / f0) / exc[EXC_DURATION]        # f(tau) = f0 exp(rate tau)
        phase = 2.0 * math.pi * f0 * (math.exp(rate * tau) - 1.0) / rate
    else:
        phase = 2.0 * math.pi * f0 * tau
    ref[dof] += exc[EXC_AMP] * math.sin(phase)
