"""How fast the coils could settle chosen DOFs of a loaded carrier from its
initial pose into their 2 % bands: the time any controller needs at least, in
every DOF at once (sim_plant.fastest_move is Z alone, the others held still).

The carrier is the plant's rigid body (sim_plant.dynamics.derivative) with the
coil currents as its inputs, each within its current limit and slewing at most
at what the amplifier's clamp drives through the coil's inductance (V / L; the
resistance's drop, which slows it further, is left out).  At a pose the
accelerations are affine in the currents (Lorentz forces), so along a guessed
trajectory they are linearised in the pose and its rates, and whether the DOFs
can be inside their bands from time T on (every DOF at rest within its band for
the last HOLD_S, none swinging past SWING times its offset, short of the
stops) is a linear program; its solution is the next guess
(successive linearisation, a trust region around the last one, least |current
change from the holding currents| as the tie-break).  Bisection on T.

Not a proof: the time step (1 ms, semi-implicit Euler) and the linearisation
(its residual against the plant is returned) can err either way by about a
step, and the current loops' lag is left out (they only slow a real move).
With the DOFs other than Z held still and a band of almost 0, it reproduces
sim_plant.fastest_move's bang-bang time to about a step (tests).
"""
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from sim_plant import layout as L
from sim_plant.build import derive, parameter_vector
from sim_plant.dynamics import N_FORCE_ROWS, derivative
from sim_plant.linearize import jacobian
from sim_plant.static_load import holding_currents

HOLD_S = 0.01            # s at rest inside every band at the end: the carrier is held, not passing through
ITERATIONS = 5           # successive linearisations per T
LEAST_BAND = (1e-6, 1e-5, 1e-7, 1e-5, 1e-5)   # m, rad: the band of a DOF with (almost) no offset
SWING = 1.0              # no DOF swings past its offset: no magnet nearer its stop than at the start
LEAST_SWING = (2e-4, 2e-3, 2e-4, 2e-3, 2e-3)  # m, rad: nor past this, for a DOF with a small offset


def _accelerations(p):
    """a(pose, rates, currents) of the rigid carrier (m/s^2, rad/s^2)."""
    amp, q, f, s = np.zeros(L.N_COIL), np.zeros((N_FORCE_ROWS, 5)), np.zeros(L.N_STATE), np.zeros(L.N_STATE)

    def accel(x, v, i):
        s[:5], s[L.VEL:L.VEL + 5], s[L.CUR:L.CUR + 5] = x, v, i
        derivative(s, p, 0.0, amp, f, q)
        return f[L.VEL:L.VEL + 5].copy()
    return accel


def _linearise(p, accel, x, v):
    """(c, K, D, B): a(x', v', i) ~ c + K x' + D v' + B i near (x, v), the currents at 0
    (sim_plant.linearize.jacobian's rows of the pose rates' derivatives)."""
    state = np.zeros(L.N_STATE)
    state[:5], state[L.VEL:L.VEL + 5] = x, v
    jac = jacobian(state, p)[L.VEL:L.VEL + 5]
    k, d, b = jac[:, :5], jac[:, L.VEL:L.VEL + 5], jac[:, L.CUR:L.CUR + 5]
    return accel(x, v, np.zeros(5)) - k @ x - d @ v, k, d, b


class _Rows:
    """A sparse constraint matrix built a row at a time: (row, column, value) triplets
    and each row's right-hand side."""

    def __init__(self):
        self.rows, self.cols, self.vals, self.rhs = [], [], [], []

    def put(self, col, val):
        self.rows.append(len(self.rhs)), self.cols.append(col), self.vals.append(val)

    def end(self, rhs):
        self.rhs.append(rhs)

    def matrix(self, n_cols):
        return sp.csr_matrix((self.vals, (self.rows, self.cols)), shape=(len(self.rhs), n_cols))


def _plan(p, accel, x0, guess, n, settle_step, band, settled, still, limit, slew, hold, dt, trust):
    """The LP for one T; (pose, rates, currents) per step (n x 5 each) or None.
    Variables per step k: pose and rates after it, currents during it; then |i - hold|."""
    nx = 15 * n
    xi, vi, ii = (lambda k: 15 * k), (lambda k: 15 * k + 5), (lambda k: 15 * k + 10)
    eq = _Rows()                  # the dynamics, semi-implicit Euler
    for k in range(n):
        xb, vb = (x0, np.zeros(5)) if k == 0 else (guess[0][k - 1], guess[1][k - 1])
        c, km, dm, bm = _linearise(p, accel, xb, vb)
        for d in range(5):         # v_k+1 - v_k - dt (K x_k + D v_k + B i_k) = dt c
            eq.put(vi(k) + d, 1.0)
            for j in range(5):
                eq.put(ii(k) + j, -dt * bm[d, j])
                if k > 0:
                    eq.put(xi(k - 1) + j, -dt * km[d, j])
                    eq.put(vi(k - 1) + j, -dt * dm[d, j] - (1.0 if j == d else 0.0))
            eq.end(dt * (c[d] + (km[d] @ x0 if k == 0 else 0.0)))
            eq.put(xi(k) + d, 1.0)  # x_k+1 - x_k - dt v_k+1 = 0
            eq.put(vi(k) + d, -dt)
            if k > 0:
                eq.put(xi(k - 1) + d, -1.0)
            eq.end(x0[d] if k == 0 else 0.0)
    ub = _Rows()                  # the currents' slew, and |i - hold| for the tie-break
    for k in range(n):
        for j in range(5):
            for sign in (1.0, -1.0):           # slew from the last step's current (0 A at the release)
                ub.put(ii(k) + j, sign)
                if k > 0:
                    ub.put(ii(k - 1) + j, -sign)
                ub.end(slew[j])
                ub.put(ii(k) + j, sign)          # sign (i - hold) <= |i - hold|
                ub.put(nx + 5 * k + j, -1.0)
                ub.end(sign * hold[j])
    # scaled to um, mm/s and A (HiGHS is slow on metres)
    col_scale = np.r_[np.tile(np.r_[np.full(5, 1e-6), np.full(5, 1e-3), np.ones(5)], n), np.ones(5 * n)]
    row_scale = np.tile([1e-3, 1e-6] * 5, n)
    a_eq = sp.diags(1.0 / row_scale) @ eq.matrix(nx + 5 * n) @ sp.diags(col_scale)
    b_eq = np.array(eq.rhs) / row_scale
    a_ub = ub.matrix(nx + 5 * n) @ sp.diags(col_scale)
    resting = n - int(round(HOLD_S / dt))
    wide = np.maximum(SWING * np.abs(x0), LEAST_SWING)
    bounds = []
    for k in range(n):
        for d in range(5):
            inside = k >= resting or d in still or (d in settled and k >= settle_step - 1)
            lo, hi = (-band[d], band[d]) if inside else (-wide[d], wide[d])
            if trust is not None:
                lo, hi = max(lo, guess[0][k, d] - trust[d]), min(hi, guess[0][k, d] + trust[d])
            if lo > hi:
                return None
            bounds.append((lo / 1e-6, hi / 1e-6))
        bounds += [(0.0, 0.0) if k >= resting else (None, None)] * 5
        bounds += [(-lim, lim) for lim in limit]
    bounds += [(0.0, None)] * (5 * n)
    cost = np.r_[np.zeros(nx), np.ones(5 * n)]
    res = linprog(cost, A_ub=a_ub, b_ub=ub.rhs, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status != 0:
        return None
    z = (res.x * col_scale)[:nx].reshape(n, 15)
    return z[:, :5], z[:, 5:10], z[:, 10:]


def _residual(accel, x0, plan, dt):
    """Largest |plant acceleration - the plan's| along the plan (m/s^2 or rad/s^2)."""
    x, v, i = plan
    worst = 0.0
    for k in range(len(x)):
        xk, vk = (x0, np.zeros(5)) if k == 0 else (x[k - 1], v[k - 1])
        worst = max(worst, float(np.max(np.abs(accel(xk, vk, i[k]) - (v[k] - vk) / dt))))
    return worst


def fastest_settle(plant, current_limit, drive_v, coil_inductance, payload_kg, dofs=("Z", "psi"),
                   band_fraction=0.02, still=(), dt=1e-3, t_max=0.15, tolerance=1e-3):
    """(seconds, residual, plan): the least T after which the named DOFs stay inside
    band_fraction of their initial offsets (plant["initial"]), every DOF at rest
    in its band at the end, the DOFs in `still` inside theirs throughout; None
    when no T up to t_max works.  drive_v: the most volts across a coil (the
    clamp times the amplifier gain).  plan: (pose, rates, currents) per dt step."""
    plant = dict(plant, payload_mass=payload_kg)
    p = parameter_vector(plant, derive(plant))
    accel = _accelerations(p)
    x0 = np.array([plant["initial"][name] for name in L.DOF_NAMES], dtype=float)
    band = np.maximum(band_fraction * np.abs(x0), LEAST_BAND)
    settled = [L.DOF_NAMES.index(name) for name in dofs]
    still = [L.DOF_NAMES.index(name) for name in still]
    limit = np.asarray(current_limit, dtype=float)
    slew = drive_v / np.asarray(coil_inductance, dtype=float) * dt
    hold = holding_currents(plant, payload_kg)
    trust = 0.25 * np.maximum(np.abs(x0), 1e-4)

    def attempt(t):
        n = int(round((t + HOLD_S + 0.02) / dt))
        settle_step = int(round(t / dt))
        tau = np.clip(1.0 - np.arange(1, n + 1)[:, None] * dt / t, 0.0, 1.0)
        plan = (x0 * tau, np.zeros((n, 5)), None)          # first guess: straight in, at rest
        for it in range(ITERATIONS):
            plan = _plan(p, accel, x0, plan, n, settle_step, band, settled, still, limit, slew, hold, dt,
                         None if it == 0 else trust)
            if plan is None:
                return None
        return plan

    plan = attempt(t_max)
    if plan is None:
        return None
    lo, hi = 0.0, t_max
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        trial = attempt(mid)
        if trial is None:
            lo = mid
        else:
            hi, plan = mid, trial
    return hi, _residual(accel, x0, plan, dt), plan
