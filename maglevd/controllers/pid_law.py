"""PID with the derivative on the filtered measurement and a clamped integrator
(paper 001 §3), optionally the bang-bang hybrid near saturation.

    u = kp e + z + kd (r_dot - y_dot),  dz/dt = ki e,  |z| <= z_max
Integral separation (band > 0): z integrates only while |e| <= band, so a
large initial error does not wind it up into an overshoot.  With the hybrid on, |e| > threshold commands the full level with the sign of
e (bang-bang) and holds the integrator; inside the threshold the linear law
takes over (paper 001: "bang-bang control for near saturation in conjunction
with a high performance pole-placement controller").
"""
from hal.kernel_jit import kernel_jit


@kernel_jit
def integrates(e, band, bang_threshold):
    """True when the integrator takes this sample's error: inside the band (if any)
    and not in the bang-bang region (if on)."""
    if bang_threshold > 0.0 and abs(e) > bang_threshold:
        return False
    return band <= 0.0 or abs(e) <= band


@kernel_jit
def pid_update(e, de, kp, ki, kd, z_max, dt, state, z_idx, band, bang_threshold, bang_level):
    """One loop: returns u; the integrator lives in state[z_idx]."""
    if bang_threshold > 0.0 and abs(e) > bang_threshold:
        return bang_level if e > 0.0 else -bang_level
    z = state[z_idx] + (ki * e * dt if integrates(e, band, bang_threshold) else 0.0)
    if z > z_max:
        z = z_max
    elif z < -z_max:
        z = -z_max
    state[z_idx] = z
    return kp * e + z + kd * de
