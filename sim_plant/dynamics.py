"""Equations of motion of the carrier, its coils and its sensor front ends.

Rigid body (paper 000 eq. 2.13-2.17): m X'' = F_X, m Z'' = F_Z - m g,
Iz theta'' = T_Z, Iy phi'' = T_Y, Ix psi'' = T_X, with the forces and torques
summed over the four magnets at their displaced positions (eq. 2.24) from the
wire-dipole magnetics (sim_plant.magnetics).  Y is held fixed.

Coils (paper 001 eq. 8-9): L dI/dt = K_A u - R I - e, with u the amplifier
input clamped to +-amp_clamp and e the motional EMF, which by reciprocity is
the generalised force per ampere times the generalised velocity.

Sensor front ends: first order at the sensor bandwidth, driven by the
small-angle sensor geometry of paper 001 eq. 12-13.
"""
import math

from sim_plant.layout import (
    CUR,
    N_COIL,
    P_A,
    P_AMP_CLAMP,
    P_AMP_GAIN,
    P_AMP_LIMIT,
    P_AMP_LIMIT_END,
    P_B1,
    P_B2,
    P_BACK_EMF,
    P_DIPOLE,
    P_EDDY_DAMPING,
    P_FLOOR_AMP_X,
    P_FLOOR_AMP_Z,
    P_FLOOR_FREQ,
    P_GRAVITY,
    P_IX,
    P_IY,
    P_IZ,
    P_L,
    P_LEV_TURNS,
    P_MASS,
    P_R,
    P_RDRIFT,
    P_RDRIFT_T0,
    P_RUBBER_CURRENT,
    P_SENSOR_AS,
    P_SENSOR_BS,
    P_SENSOR_TAU,
    P_STAB_TURNS,
    P_STOP_DAMPING,
    P_STOP_LATERAL,
    P_STOP_STIFFNESS,
    P_STOP_VERTICAL,
    P_X0,
    P_XP,
    P_XS,
    P_Z0,
    P_ZP,
    PHI,
    PSI,
    SENS,
    THETA,
    VEL,
    X,
    Z,
)
from sim_plant.magnetics import MU0_OVER_2PI, wire_pair_wrench
from sim_plant.plant_jit import inlined_plant_jit, plant_jit

TWO_PI = 2.0 * math.pi
# rows of the generalised-force scratch q
ROW_TOTAL, ROW_SENSOR, ROW_PASSIVE = N_COIL + 1, N_COIL + 2, N_COIL + 3
N_FORCE_ROWS = N_COIL + 4


@plant_jit
def magnet_layout(p, k):
    """Body position (x, y) of magnet k = A, B, C, D (eq. 2.22) and its
    stabilizer and levitator channels (paper 000 §II-B)."""
    a, b1, b2 = p[P_A], p[P_B1], p[P_B2]
    if k == 0:
        return -b1, a, 0, 2     # A: inner track II, I1, IA
    if k == 1:
        return b1, a, 0, 2      # B: inner track III, I1, IA (= IB)
    if k == 2:
        return -b2, -a, 1, 3    # C: outer track I, I2, IC
    return b2, -a, 1, 4         # D: outer track IV, I2, ID


@plant_jit
def stop_force(gap_excess, rate, k, c):
    """Compression-only contact force of a stop penetrated by gap_excess > 0."""
    if gap_excess <= 0.0:
        return 0.0
    f = k * gap_excess + c * rate
    return f if f > 0.0 else 0.0


@plant_jit
def add_wrench(q, row, scale, fx, fz, tx, ty, tz, rx, ry, rz):
    """Add scale * (force at body offset r, torque) to the generalised force
    q[row], ordered as the pose (X, theta, Z, phi, psi)."""
    q[row, X] += scale * fx
    q[row, Z] += scale * fz
    q[row, THETA] += scale * (-ry * fx + tz)          # T_Z
    q[row, PHI] += scale * (rz * fx - rx * fz + ty)   # T_Y
    q[row, PSI] += scale * (ry * fz + tx)             # T_X


@plant_jit
def magnet_offsets(x, p, k):
    """Eq. 2.24 for magnet k: its body offset (rx, ry, rz) from the CoM, its
    track-relative position (xr, zr) and velocity (vx, vz)."""
    bx, by, _, _ = magnet_layout(p, k)
    th, ph, ps = x[THETA], x[PHI], x[PSI]
    rx = bx - th * by
    ry = by + th * bx
    rz = -ph * bx + ps * by
    xr = x[X] - th * by
    zr = x[Z] + rz
    vx = x[VEL + X] - x[VEL + THETA] * by
    vz = x[VEL + Z] - x[VEL + PHI] * bx + x[VEL + PSI] * by
    return rx, ry, rz, xr, zr, vx, vz


@inlined_plant_jit
def magnetic_forces(x, p, q):
    """The magnetic generalised forces on the pose (X, theta, Z, phi, psi), which
    depend on the pose alone: q[0] from the rubber magnets, q[1 + ch] per ampere
    of coil channel ch.  The plant's costly part (24 wire-dipole wrenches)."""
    for r in range(N_COIL + 1):
        for i in range(5):
            q[r, i] = 0.0
    uz = p[P_DIPOLE]
    ux = uz * x[PHI]              # dipole tilted with the carrier (small angles)
    uy = -uz * x[PSI]
    c_rubber = MU0_OVER_2PI * p[P_RUBBER_CURRENT]
    c_lev = MU0_OVER_2PI * p[P_LEV_TURNS]
    c_stab = -MU0_OVER_2PI * p[P_STAB_TURNS]   # sign: +I pushes the magnet to +X
    for k in range(4):
        _, _, ch_stab, ch_lev = magnet_layout(p, k)
        rx, ry, rz, xr, zr, _, _ = magnet_offsets(x, p, k)
        fx, fz, tx, ty, tz = wire_pair_wrench(xr, zr, ux, uy, uz, p[P_XP], -p[P_ZP], -1.0)
        add_wrench(q, 0, c_rubber, fx, fz, tx, ty, tz, rx, ry, rz)
        fx, fz, tx, ty, tz = wire_pair_wrench(xr, zr, ux, uy, uz, p[P_X0], -p[P_Z0], -1.0)
        add_wrench(q, 1 + ch_lev, c_lev, fx, fz, tx, ty, tz, rx, ry, rz)
        fx, fz, tx, ty, tz = wire_pair_wrench(xr, zr, ux, uy, uz, p[P_XS], 0.0, 1.0)
        add_wrench(q, 1 + ch_stab, c_stab, fx, fz, tx, ty, tz, rx, ry, rz)


@inlined_plant_jit
def passive_forces(x, p, q, row):
    """Into q[row]: gravity, eddy-current damping in the aluminium track and the
    mechanical stops at the ends of travel, acting on each magnet (cheap; they
    depend on the velocities too)."""
    for i in range(5):
        q[row, i] = 0.0
    k_stop, c_stop = p[P_STOP_STIFFNESS], p[P_STOP_DAMPING]
    lat, vert = p[P_STOP_LATERAL], p[P_STOP_VERTICAL]
    for k in range(4):
        rx, ry, rz, xr, zr, vx, vz = magnet_offsets(x, p, k)
        f_eddy = -p[P_EDDY_DAMPING] * vz
        f_lat = -stop_force(xr - lat, vx, k_stop, c_stop) + stop_force(-xr - lat, -vx, k_stop, c_stop)
        f_vert = -stop_force(zr - vert, vz, k_stop, c_stop) + stop_force(-zr - vert, -vz, k_stop, c_stop)
        add_wrench(q, row, 1.0, f_lat, f_eddy + f_vert, 0.0, 0.0, 0.0, rx, ry, rz)
    q[row, Z] -= p[P_MASS] * p[P_GRAVITY]


@plant_jit
def generalized_forces(x, p, q):
    """Generalised forces on the pose (X, theta, Z, phi, psi): q[0] from the
    rubber magnets, gravity, eddy damping and stops; q[1 + ch] per ampere of
    coil channel ch."""
    magnetic_forces(x, p, q)
    passive_forces(x, p, q, ROW_PASSIVE)
    for i in range(5):
        q[0, i] += q[ROW_PASSIVE, i]


@plant_jit
def floor_acceleration(p, t):
    """Acceleration (a_x, a_z) of the floor and tracks, a sine at floor_freq
    (no sine evaluated on a still floor: four per step were 6 % of a cycle)."""
    if p[P_FLOOR_AMP_X] == 0.0 and p[P_FLOOR_AMP_Z] == 0.0:
        return 0.0, 0.0
    w = TWO_PI * p[P_FLOOR_FREQ]
    s = -w * w * math.sin(w * t)
    return p[P_FLOOR_AMP_X] * s, p[P_FLOOR_AMP_Z] * s


@plant_jit
def sensor_displacements(x, p, h):
    """Paper 001 eq. 13: what the five gap sensors see, as displacements (m)."""
    a_s, b_s = p[P_SENSOR_AS], p[P_SENSOR_BS]
    h[0] = -b_s * x[THETA] + x[X]
    h[1] = -a_s * x[PHI] + x[Z]
    h[2] = b_s * x[THETA] + x[X]
    h[3] = a_s * x[PHI] + b_s * x[PSI] + x[Z]
    h[4] = a_s * x[PHI] - b_s * x[PSI] + x[Z]


@plant_jit
def coil_resistance(p, ch, t):
    """R of channel ch at time t, with any drift a scenario has started."""
    dt = t - p[P_RDRIFT_T0 + ch]
    if dt < 0.0:
        dt = 0.0
    return p[P_R + ch] * (1.0 + p[P_RDRIFT + ch] * dt)


@plant_jit
def derivative(x, p, t, amp_in, dxdt, q):
    """dx/dt of the whole stage for amplifier input voltages amp_in (held);
    q is float64[9, 5] scratch (ROW_*): generalised forces per source, their
    total, sensor displacements, passive forces."""
    magnetic_forces(x, p, q)
    rates(x, p, t, amp_in, dxdt, q)


@inlined_plant_jit
def rates(x, p, t, amp_in, dxdt, q):
    """dx/dt given the magnetic forces already in q[0:6] (magnetic_forces):
    the passive forces are evaluated here, at x."""
    passive_forces(x, p, q, ROW_PASSIVE)
    ax, az = floor_acceleration(p, t)
    m = p[P_MASS]
    inertia_x, inertia_y, inertia_z = p[P_IX], p[P_IY], p[P_IZ]
    total = q[ROW_TOTAL]
    for i in range(5):
        qi = q[0, i] + q[ROW_PASSIVE, i]
        for ch in range(N_COIL):
            qi += q[1 + ch, i] * x[CUR + ch]
        total[i] = qi
        dxdt[i] = x[VEL + i]
    dxdt[VEL + X] = total[X] / m - ax          # the tracks accelerate under the carrier
    dxdt[VEL + Z] = total[Z] / m - az
    dxdt[VEL + THETA] = total[THETA] / inertia_z
    dxdt[VEL + PHI] = total[PHI] / inertia_y
    dxdt[VEL + PSI] = total[PSI] / inertia_x
    gain = p[P_AMP_GAIN]
    for ch in range(N_COIL):
        u = amp_in[ch]
        clamp = p[P_AMP_CLAMP]
        if t < p[P_AMP_LIMIT_END + ch]:            # injected fault: the amplifier output is stuck
            u = p[P_AMP_LIMIT + ch]
        if u > clamp:
            u = clamp
        elif u < -clamp:
            u = -clamp
        emf = 0.0
        if p[P_BACK_EMF] != 0.0:
            for i in range(5):
                emf += q[1 + ch, i] * x[VEL + i]
        dxdt[CUR + ch] = (gain * u - coil_resistance(p, ch, t) * x[CUR + ch] - emf) / p[P_L + ch]
    h = q[ROW_SENSOR]
    sensor_displacements(x, p, h)
    tau = p[P_SENSOR_TAU]
    for j in range(5):
        dxdt[SENS + j] = (h[j] - x[SENS + j]) / tau
