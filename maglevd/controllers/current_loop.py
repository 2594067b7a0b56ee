"""Inner current loops: one PI per coil, current command -> amplifier volts.

    v = ff i_cmd + kp e + z,   e = i_cmd - i_meas,   dz/dt = ki e
with the output clamped to +-v_clamp (the amplifiers' +-9 V) and conditional
integration for anti-windup: z does not integrate while the output is
saturated in the direction e pushes it.  With kp = L wc / K_A, ki = R wc / K_A
the PI zero cancels the coil pole R/L (paper 001 eq. 8-9) and the loop closes
at wc.
"""
from hal.kernel_jit import kernel_jit


@kernel_jit
def current_loops(i_cmd, i_meas, kp, ki, ff, v_clamp, dt, integ, off, amp_volts):
    """PI per coil; gains kp, ki, ff are arrays of 5, integ[off:off+5] the state."""
    for k in range(5):
        e = i_cmd[k] - i_meas[k]
        v = ff[k] * i_cmd[k] + kp[k] * e + integ[off + k]
        if v > v_clamp:
            v = v_clamp
            if e < 0.0:
                integ[off + k] += ki[k] * e * dt
        elif v < -v_clamp:
            v = -v_clamp
            if e > 0.0:
                integ[off + k] += ki[k] * e * dt
        else:
            integ[off + k] += ki[k] * e * dt
        z = integ[off + k]
        if z > v_clamp:
            integ[off + k] = v_clamp
        elif z < -v_clamp:
            integ[off + k] = -v_clamp
        amp_volts[k] = v
