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
a correction per DOF.  Where `observer.initial_load_std` is set (the fast
designs: the payload is not known at the release) Z's filter starts from the
steady-state covariance with that variance added on its bias, and runs the
Riccati recursion for the time-varying Kalman gain until it is back within
START_TOLERANCE of the steady-state one (about 30 ms): the bias then takes up
the release within a millisecond instead of some ten.  Z alone: it carries
the load, and the covariance is controller state (logged: six more values).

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
Z = 2                           # the DOF whose bias carries the load (and that can start uncertain about it)
BIAS_Z = N_OBS * Z + 2          # est index of Z's acceleration bias (y, y', d per DOF)
MASS_SCALED_DOFS = (0,)         # X: with observer.mass_from_load, the DOF whose input acts on the learnt mass
START_TOLERANCE = 1e-3          # the start-up gains end within this fraction of the steady-state ones
N_COV = 6                       # observer_step's cov: Z's covariance, upper triangle (p00 p01 p02 p11 p12 p22)


def discrete_model(a, b, dt):
    """(Ad 3x3, Bd 3) of y'' = a y + b u + d, d' = 0, zero-order hold over dt."""
    from scipy.linalg import expm          # at start only: scipy stays out of a plain sim's import time
    ac = np.array([[0.0, 1.0, 0.0], [a, 0.0, 1.0], [0.0, 0.0, 0.0]])
    m = np.zeros((4, 4))
    m[:3, :3] = ac
    m[1, 3] = b
    e = expm(m * dt)
    return e[:3, :3], e[:3, 3]


def _process_noise(pose_noise, bandwidth_hz, bias_hz, dt):
    """(r, q) of one DOF: the pose noise variance per sample, and the per-sample
    process noise diag(0, q_a, q_d) (white acceleration and jerk, module doc)."""
    r = pose_noise ** 2
    wo, wd = 2 * np.pi * bandwidth_hz, 2 * np.pi * bias_hz
    return r, np.diag([0.0, r * dt * wo ** 4 * dt, r * dt * wd ** 6 * dt])


def _steady_state(ad, r, q):
    """(L, P) of one DOF with pose noise variance r and process noise q (_process_noise):
    the steady-state gain and the covariance after a correction."""
    from scipy.linalg import solve_discrete_are
    c = np.array([[1.0, 0.0, 0.0]])
    p = solve_discrete_are(ad.T, c.T, q, np.array([[r]]))          # before the correction
    gain = (p @ c.T / (c @ p @ c.T + r)).ravel()
    return gain, p - np.outer(gain, c @ p)


def observer_gains(accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt):
    """(ad [5, 9], bd [5, 3], l [5, 3]) for the five DOFs, flattened per DOF (new
    arrays; the design is solved once per process for each set of arguments: a
    campaign varies the plant, not the observer's nominal model)."""
    return tuple(a.copy() for a in _observer_design(_key(accel_per_pose, accel_per_u, pose_noise, bandwidth_hz,
                                                         bias_hz, dt))[:3])


def startup_gains(accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt, initial_load_std):
    """(noise [3], p0 [N_COV]) for observer_step's start: Z's pose noise variance r
    and process noise q_a, q_d per sample, and the covariance its filter starts
    from -- the steady-state one with initial_load_std^2 added on the bias (the
    payload not known at the release), as its upper triangle; zeros where
    initial_load_std is 0 (the steady-state gain from the first sample)."""
    _, _, _, noise, p_ss = _observer_design(_key(accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt))
    p0 = np.zeros(N_COV)
    if initial_load_std > 0.0:
        p = p_ss[Z].reshape(3, 3).copy()
        p[2, 2] += float(initial_load_std) ** 2
        p0[:] = p[np.triu_indices(3)]
    return noise[Z].copy(), p0


def _key(*args):
    *arrays, dt = args
    return tuple(tuple(float(v) for v in arg) for arg in arrays) + (float(dt),)


@functools.lru_cache(maxsize=64)
def _observer_design(key):
    accel_per_pose, accel_per_u, pose_noise, bandwidth_hz, bias_hz, dt = key
    ad, bd, gain = np.zeros((5, 9)), np.zeros((5, 3)), np.zeros((5, 3))
    noise, p_ss = np.zeros((5, 3)), np.zeros((5, 9))
    for j in range(5):
        a_d, b_d = discrete_model(accel_per_pose[j], accel_per_u[j], dt)
        ad[j], bd[j] = a_d.ravel(), b_d
        r, q = _process_noise(pose_noise[j], bandwidth_hz[j], bias_hz[j], dt)
        gain[j], p = _steady_state(a_d, r, q)
        p_ss[j] = p.ravel()
        noise[j] = (r, q[1, 1], q[2, 2])
    return ad, bd, gain, noise, p_ss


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
def _covariance_step(ad, a, noise, cov):
    """One predict-correct step of one DOF's covariance, kept as its upper
    triangle cov[0:6] (p00 p01 p02 p11 p12 p22; a = 9 j into ad; noise: its r,
    q_a, q_d): P- = Ad P Ad^T + diag(0, q_a, q_d), K = P- c^T / (c P- c^T + r),
    P = P- - K c P-, with c = [1 0 0].  Returns the gain K (3)."""
    p00, p01, p02, p11, p12, p22 = cov[0], cov[1], cov[2], cov[3], cov[4], cov[5]
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = (ad[a], ad[a + 1], ad[a + 2], ad[a + 3], ad[a + 4], ad[a + 5],
                                                   ad[a + 6], ad[a + 7], ad[a + 8])
    # M = Ad P
    m00, m01, m02 = a00 * p00 + a01 * p01 + a02 * p02, a00 * p01 + a01 * p11 + a02 * p12, a00 * p02 + a01 * p12 + a02 * p22
    m10, m11, m12 = a10 * p00 + a11 * p01 + a12 * p02, a10 * p01 + a11 * p11 + a12 * p12, a10 * p02 + a11 * p12 + a12 * p22
    m20, m21, m22 = a20 * p00 + a21 * p01 + a22 * p02, a20 * p01 + a21 * p11 + a22 * p12, a20 * p02 + a21 * p12 + a22 * p22
    # P- = M Ad^T + Q (symmetric)
    q00 = m00 * a00 + m01 * a01 + m02 * a02
    q01 = m00 * a10 + m01 * a11 + m02 * a12
    q02 = m00 * a20 + m01 * a21 + m02 * a22
    q11 = m10 * a10 + m11 * a11 + m12 * a12 + noise[1]
    q12 = m10 * a20 + m11 * a21 + m12 * a22
    q22 = m20 * a20 + m21 * a21 + m22 * a22 + noise[2]
    s = q00 + noise[0]
    k0, k1, k2 = q00 / s, q01 / s, q02 / s
    cov[0], cov[1], cov[2] = q00 - k0 * q00, q01 - k0 * q01, q02 - k0 * q02
    cov[3], cov[4], cov[5] = q11 - k1 * q01, q12 - k1 * q02, q22 - k2 * q02
    return k0, k1, k2


@kernel_jit
def _near(k, steady):
    return abs(k - steady) <= START_TOLERANCE * abs(steady)


@kernel_jit
def observer_step(pose, coil_currents, ad, bd, gain, mass_scaled, est, rates, started, noise_z, p0_z, cov_z):
    """One predict-correct step of the five filters.  est: float64[15] (y, y', d
    per DOF); rates: float64[5] out, which first holds the measured modal
    currents (u = T I): rates[j] is read as u_j before it is overwritten with
    the rate of DOF j.  mass_scaled[j] = 1: DOF j's input acts on the carrier's
    mass (load_mass_ratio), not the nominal one.  Before `started` the filters
    start at rest on the pose, and Z's covariance cov_z at p0_z (startup_gains;
    zeros: none).  While cov_z is not zero Z's gain is the time-varying Kalman
    gain (_covariance_step, on Z's r, q_a, q_d in noise_z); once that is within
    START_TOLERANCE of the steady-state gain, cov_z is zeroed and the
    steady-state gain goes on."""
    u_meas = rates
    modal_from_currents(coil_currents, u_meas)
    inv_ratio = 1.0 / load_mass_ratio(est)
    for j in range(5):
        if mass_scaled[j] != 0.0:
            u_meas[j] *= inv_ratio
        o, a = 3 * j, 9 * j
        if not started:
            est[o], est[o + 1], est[o + 2] = pose[j], 0.0, 0.0
            rates[j] = 0.0
            if j == Z:
                for i in range(N_COV):
                    cov_z[i] = p0_z[i]
            continue
        l0, l1, l2 = gain[o], gain[o + 1], gain[o + 2]
        if j == Z and cov_z[0] != 0.0:
            l0, l1, l2 = _covariance_step(ad, a, noise_z, cov_z)
            if _near(l0, gain[o]) and _near(l1, gain[o + 1]) and _near(l2, gain[o + 2]):
                for i in range(N_COV):           # the start-up is over: the steady-state gain from the next sample
                    cov_z[i] = 0.0
        y, v, d = est[o], est[o + 1], est[o + 2]
        yp = ad[a] * y + ad[a + 1] * v + ad[a + 2] * d + bd[o] * u_meas[j]
        vp = ad[a + 3] * y + ad[a + 4] * v + ad[a + 5] * d + bd[o + 1] * u_meas[j]
        dp = ad[a + 6] * y + ad[a + 7] * v + ad[a + 8] * d + bd[o + 2] * u_meas[j]
        innov = pose[j] - yp
        est[o] = yp + l0 * innov
        est[o + 1] = vp + l1 * innov
        est[o + 2] = dp + l2 * innov
        rates[j] = est[o + 1]
