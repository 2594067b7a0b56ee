"""Reference pose: fixed offsets plus an optional excitation on one DOF.

Excitation (for closed-loop frequency responses): kind 1 = logarithmic chirp
from f0 to f1 Hz over the duration (equal time per decade, so the low
frequencies get as many periods as the high ones), kind 2 = sine at f0;
dof 0..4, -1 = none.
"""
import math

from numba import njit

EXC_DOF, EXC_KIND, EXC_AMP, EXC_F0, EXC_F1, EXC_START, EXC_DURATION = range(7)
CHIRP, SINE = 1, 2


@njit(cache=True, nogil=True)
def reference(t, ref0, exc, ref):
    for i in range(5):
        ref[i] = ref0[i]
    dof = int(exc[EXC_DOF])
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
