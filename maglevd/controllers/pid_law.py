"""PID with the derivative on the filtered measurement and a clamped integrator
(paper 001 §3), optionally the bang-bang hybrid near saturation.

    u = kp e + z + kd (r_dot - y_dot),  dz/dt = ki e,  |z| <= z_max
With the hybrid on, |e| > threshold commands the full level with the sign of
e (bang-bang) and holds the integrator; inside the threshold the linear law
takes over (paper 001: "bang-bang control for near saturation in conjunction
with a high performance pole-placement controller").
"""
from numba import njit


@njit(cache=True, nogil=True)
def pid_update(e, de, kp, ki, kd, z_max, dt, state, z_idx, bang_threshold, bang_level):
    """One loop: returns u; the integrator lives in state[z_idx]."""
    if bang_threshold > 0.0 and abs(e) > bang_threshold:
        return bang_level if e > 0.0 else -bang_level
    z = state[z_idx] + ki * e * dt
    if z > z_max:
        z = z_max
    elif z < -z_max:
        z = -z_max
    state[z_idx] = z
    return kp * e + z + kd * de
