"""Pose rates from a steady-state Kalman filter on the linearised modal model.

Each modal DOF j (X, theta, Z, phi, psi; paper 000 eq. 3.1-3.2 decouples them
to first order) is modelled as

    y'' = a_j y + b_j u_j + d_j,     d_j' = white        (state y, y', d)

with a_j = k/m and b_j = g/m from the linearised stage (scripts/design_gains.py),
u_j the modal current *measured* by the current monitors (u = T I, eq. 3.1-3.2;
so the coils' lag (paper 001 eq. 8-9) and the clamp are in the input, not in
the model) and d_j an acceleration bias that takes up a payload, a sensor
offset or a model error.  The measurement is the pose from the gaps
(paper 001 eq. 11-13) with the sensor noise carried through that geometry.

Process noise: white acceleration of spectral density q_a = r dt w_o^4 on y'
and white jerk q_d = r dt w_d^6 on d, r the pose noise variance per sample.
For a double integrator this places the filter's poles at w_o with damping
0.71, so `observer.bandwidth_hz` is the noise-versus-tracking trade itself:
rate noise grows as w_o^1.5, lag falls as 1/w_o.  The gain is the
steady-state (DARE) solution, fixed at start; the kernel is a 3x3 predict and
a correction per DOF.

With the adaptive law the model is the fixed nominal one, never the law's
estimates: the rates the law adapts on cannot move with the estimates they
drive (the round-one reason for a model-free filter).  What the law does
change -- the currents -- enters as a measured input, as for any controller.
The one model term that moves (observer.mass_from_load, for every controller)
is X's b_j, on the carrier's mass as the filter's own Z bias gives it
(load_mass_ratio): an estimate of this filter, not of the law.
"""
import functools

import numpy as np

from hal.kernel_jit import kernel_jit
from maglevd.rt.kinematics import modal_from_currents

N_OBS = 3          # per DOF: pose, rate, acceleration bias
NOMINAL_GRAVITY = 9.81          # m/s^2, the design model's (paper 000 Table I's g)
MASS_RATIO_RANGE = (0.5, 2.0)   # load_mass_ratio's clamp
BIAS_Z = N_OBS * 2 + 2          # est index of Z's acceleration bias (y, y', d per DOF)
MASS_SCALED_DOFS = (0,)         # X: with observer.mass_from_load, the DOF whose input acts on the learnt mass


def discrete_model(a, b, dt):
    """(Ad 3x3, Bd 3) of y'' = a y + b u + d, d' = 0, zero-order hold over dt."""
    from scipy.linalg import expm          # at start only: scipy stays out of a plain sim's import time
    ac = np.array([[0.0, 1.0, 0.0], [a, 0.0, 1.0], [0.0, 0.0, 0.0]])
    m = np.zeros((4, 4))
    m[:3, :3] = ac
    m[1, 3] = b
    e = expm(m * dt)
    return e[:3, :3], e[:3, 3]


def kalman_gain(ad, pose_noise, bandwidth_hz, bias_hz, dt):
    """Steady-state filter gain L (3) for one DOF: x = x- + L (y - x-[0])."""
    from scipy.linalg import solve_discrete_are
    r = pose_noise ** 2
    wo, wd = 2 * np.pi * bandwidth_hz, 2 * np.pi * bias_hz
    q = np.diag([0.0, r * dt * wo ** 4 * dt, r * dt * wd ** 6 * dt])   # white accel and jerk, per sample
    c = np.array([[1.0, 0.0, 0.0]])
    p = solve_discrete_are(ad.T, c.T, q, np.array([[r]]))
    return (p @ c.T / (c @ p @ c.T + r)).ravel()


def observer_gains(accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt):
    """(ad [5, 9], bd [5, 3], l [5, 3]) for the five DOFs, flattened per DOF (new
    arrays; the design is solved once per process for each set of arguments: a
    campaign varies the plant, not the observer's nominal model)."""
    key = tuple(tuple(float(v) for v in arg) for arg in (accel_per_pose, accel_per_u, pose_noise, bandwidth_hz,
                                                          bias_hz)) + (float(dt),)
    return tuple(a.copy() for a in _observer_design(key))


@functools.lru_cache(maxsize=64)
def _observer_design(key):
    accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt = key
    ad, bd, gain = np.zeros((5, 9)), np.zeros((5, 3)), np.zeros((5, 3))
    for j in range(5):
        a_d, b_d = discrete_model(accel_per_pose[j], accel_per_u[j], dt)
        ad[j], bd[j] = a_d.ravel(), b_d
        gain[j] = kalman_gain(a_d, pose_noise[j], bandwidth_hz[j], bias_hz[j], dt)
    return ad, bd, gain


@kernel_jit
def load_mass_ratio(est):
    """The carrier's mass over the nominal one, from the static load the Z bias has
    learnt: held still, a payload m on the nominal model's mass m0 is an
    acceleration bias d = -m g / m0, so (m0 + m) / m0 = 1 - d / g (clamped to
    MASS_RATIO_RANGE).  A point mass at the centre adds mass, not inertia, so it
    slows X and Z; Z's own model stays nominal, its bias being what learns the
    load (within some 20 ms at bias_hz 80).  est: float64[15] as observer_step's."""
    r = 1.0 - est[BIAS_Z] * (1.0 / NOMINAL_GRAVITY)     # as the adaptive law's gain 1/g was: logs still verify
    return min(MASS_RATIO_RANGE[1], max(MASS_RATIO_RANGE[0], r))


@kernel_jit
def observer_step(pose, coil_currents, ad, bd, gain, mass_scaled, est, rates, started):
    """One predict-correct step of the five filters.  est: float64[15] (y, y', d
    per DOF); rates: float64[5] out, which first holds the measured modal
    currents (u = T I): rates[j] is read as u_j before it is overwritten with
    the rate of DOF j.  mass_scaled[j] = 1: DOF j's input acts on the carrier's
    mass (load_mass_ratio), not the nominal one.  Before `started` the filters
    start at rest on the pose."""
    u_meas = rates
    modal_from_currents(coil_currents, u_meas)
    inv_ratio = 1.0 / load_mass_ratio(est)
    for j in range(5):
        if mass_scaled[j] != 0.0:
            u_meas[j] *= inv_ratio
        o = 3 * j
        if not started:
            est[o], est[o + 1], est[o + 2] = pose[j], 0.0, 0.0
            rates[j] = 0.0
            continue
        a = 9 * j
        y, v, d = est[o], est[o + 1], est[o + 2]
        yp = ad[a] * y + ad[a + 1] * v + ad[a + 2] * d + bd[o] * u_meas[j]
        vp = ad[a + 3] * y + ad[a + 4] * v + ad[a + 5] * d + bd[o + 1] * u_meas[j]
        dp = ad[a + 6] * y + ad[a + 7] * v + ad[a + 8] * d + bd[o + 2] * u_meas[j]
        innov = pose[j] - yp
        est[o] = yp + gain[o] * innov
        est[o + 1] = vp + gain[o + 1] * innov
        est[o + 2] = dp + gain[o + 2] * innov
        rates[j] = est[o + 1]
