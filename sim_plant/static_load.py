"""The largest payload the actuators can hold at a pose, statically (by default
the nominal pose, the operating point).

At the operating point (pose and rates zero) the accelerations are affine in the
coil currents (the coil forces are Lorentz forces, linear in current; paper 000
eq. 2.16-2.25): a(i) = a0 + A i.  Holding the carrier still needs a(i) = 0, so
i = -A^-1 a0; with a payload m the gravity term grows, i(m) is found again, and
the limit is the largest m for which every |i_k| stays within its current limit
(controller.current_loop.current_limit).  Bisection on m; the plant's own
derivative (sim_plant.dynamics.derivative) is the model, so the figure is the
simulated stage's.
"""
import copy
import math

import numpy as np

from sim_plant import layout as L
from sim_plant.build import derive, parameter_vector
from sim_plant.dynamics import derivative
from sim_plant.dynamics import N_FORCE_ROWS


def holding_currents(plant, payload_kg, pose=None):
    """Coil currents (A, I1..ID) that hold the carrier still at this pose (X theta Z
    phi psi, m and rad from the operating point; None: the nominal pose) with this payload."""
    plant = copy.deepcopy(plant)
    plant["payload_mass"] = payload_kg
    p = parameter_vector(plant, derive(plant))
    x = np.zeros(L.N_STATE)
    if pose is not None:
        x[:5] = pose
    amp, q, f = np.zeros(L.N_COIL), np.zeros((N_FORCE_ROWS, 5)), np.zeros(L.N_STATE)

    def accel(currents):
        x[L.CUR:L.CUR + L.N_COIL] = currents
        derivative(x, p, 0.0, amp, f, q)
        return f[L.VEL:L.VEL + 5].copy()
    a0 = accel(np.zeros(L.N_COIL))
    a = np.column_stack([accel(np.eye(L.N_COIL)[k]) - a0 for k in range(L.N_COIL)])
    return np.linalg.solve(a, -a0)


def static_payload_limit(plant, current_limit, hi_kg=20.0, tol_kg=1e-4, pose=None):
    """(payload kg, the coil that limits it, the currents there): the largest payload
    whose holding currents at the pose (None: nominal) are all within current_limit
    (A per coil)."""
    limit = np.asarray(current_limit, dtype=float)

    def hold(m):
        return holding_currents(plant, m, pose)

    def fits(m):
        return bool(np.all(np.abs(hold(m)) <= limit))
    if not fits(0.0):
        return 0.0, _limiting(hold(0.0), limit), hold(0.0)
    lo, hi = 0.0, hi_kg
    if fits(hi):
        return hi, None, hold(hi)
    while hi - lo > tol_kg:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo, _limiting(hold(hi), limit), hold(lo)


def initial_pose(plant):
    """The plant's configured initial pose (X theta Z phi psi), or None at the operating point."""
    pose = [plant["initial"][name] for name in L.DOF_NAMES]
    return pose if any(pose) else None


def limits_at_rest_and_start(plant, current_limit):
    """((kg, coil) at the operating point, (kg, coil) at the initial pose or None when
    the plant starts at the operating point): what a payload report compares with
    (static_payload_limit).  From paper 000's Table II offsets the second is lower:
    the gaps are larger and the repulsion per ampere smaller."""
    kg, coil, _ = static_payload_limit(plant, current_limit)
    pose = initial_pose(plant)
    if pose is None:
        return (kg, coil), None
    kg0, coil0, _ = static_payload_limit(plant, current_limit, pose=pose)
    return (kg, coil), (kg0, coil0)


def payload_capacity(plant, current_limit, pose=None):
    """(payload kg, coil): static_payload_limit in closed form.  The payload is a
    point mass at the centre, so it adds weight and no moment: at a fixed pose the
    holding currents are affine in it, i(m) = i(0) + m (i(1 kg) - i(0)), and each
    coil's limit is where |i_k(m)| reaches current_limit[k].  Two solves instead
    of a bisection (a campaign report asks it of every run; tests/test_campaign.py
    checks it against the bisection)."""
    limit = np.asarray(current_limit, dtype=float)
    i0, _, most, coil = _payload_bounds(plant, limit, pose)
    if np.any(np.abs(i0) > limit):
        return 0.0, _limiting(i0, limit)
    return most, coil


def payload_range(plant, current_limit, pose=None):
    """(least, most) payload kg the coils can hold still at the pose (None: nominal),
    every coil within current_limit (A); negative is a net pull.  The carrier's
    vertical force range there is (its mass + that) x g (sim_plant.fastest_move)."""
    _, least, most, _ = _payload_bounds(plant, np.asarray(current_limit, dtype=float), pose)
    return least, most


def _payload_bounds(plant, limit, pose):
    """(holding currents empty, least kg, most kg, the coil that sets the most): each
    coil's |i0 + m di| <= limit bounds m on both sides (holding currents affine in m)."""
    i0 = holding_currents(plant, 0.0, pose)
    di = holding_currents(plant, 1.0, pose) - i0
    least, most, coil = -math.inf, math.inf, None
    for k in range(L.N_COIL):
        if di[k] != 0.0:
            up = ((limit[k] if di[k] > 0 else -limit[k]) - i0[k]) / di[k]
            down = ((-limit[k] if di[k] > 0 else limit[k]) - i0[k]) / di[k]
            least = max(least, down)
            if up < most:
                most, coil = up, L.COIL_NAMES[k]
    return i0, least, most, coil


def reachable_currents(plant, current_limit):
    """Per coil the current it can hold: the command limit, or less where the
    amplifier's clamp over the coil's resistance (K_A clamp / R, paper 001
    eq. 8-9 at rest) cannot drive that much."""
    derived = derive(plant)
    r = np.array([derived[f"R_{name}"][0] for name in L.COIL_NAMES])
    return np.minimum(np.asarray(current_limit, dtype=float), plant["amplifier_gain"] * plant["amplifier_clamp"] / r)


def _limiting(currents, limit):
    return L.COIL_NAMES[int(np.argmax(np.abs(currents) / limit))]
