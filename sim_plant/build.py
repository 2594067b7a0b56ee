"""Stage parameters from the configuration, with the derivation of every number
the papers leave out.  Each derived value can be overridden in the config
(a non-null value is used as given).

Derivations (paper 000 Table I unless noted; all SI):

dipole        u_z = Br V / mu0 for one NdFeB magnet (Assumption D):
              1.0 T * (7 x 25 x 50 mm^3) / mu0 = 6.96 A m^2.
inertias      uniform box of the carrier mass, 200 (x) x 270 (y) x 8 (z) mm:
              Ix = m (y^2 + z^2) / 12, Iy = m (x^2 + z^2) / 12, Iz = m (x^2 + y^2) / 12.
              The payload is a point mass at the centre: it adds mass, not inertia.
rubber_current  Assumption B: each rubber magnet is one loop, i.e. a pair of
              wires at (+-xp, -zp) with currents +-Ip.  Ip is set so the four
              loops carry the empty carrier's weight at the nominal gap with the
              coils off: 4 Ip Fz1(0, 0) = m g, Fz1 the lift per ampere of one loop.
              Check: a rubber loop of height t has Ip = Br t / mu0, so Ip is
              reported with the height it implies for Br = 0.2 T.
coil_resistance  R = rho_Cu * wire length / (pi d^2 / 4), d = 0.5 mm.
              Levitator coil: an oblong loop round the slot, 2 (track_length + 2 x0)
              per turn, 110 turns; IA drives tracks II and III in series.
              Stabilizer: on each side of the slot a bundle of 160 turns of an
              oblong loop in the vertical plane, 2 (track_length + coil_height) per
              turn; I1 drives both sides of tracks II and III (4 bundles), I2 of
              tracks I and IV.
coil_inductance  each long oblong coil is two parallel bundles of length
              track_length at spacing s:  L = mu0 N^2 l / pi * ln(s / GMR), with the
              bundle a round section of N wires, radius r = d sqrt(N / pi),
              GMR = r e^(-1/4).  Series coils add; mutual coupling is neglected.
amplifier_gain  chosen so the clamp (+-9 V) reaches the current that carries a
              250 g payload on the levitators with 2x margin, inside the
              +-50 V rail of the paper's CMC amplifiers: K_A = 5 V/V.
eddy_damping  a dipole moving normal to a thin conducting sheet at distance h
              feels F = -c v with c = sigma t 3 mu0^2 u_z^2 / (64 pi h^4)
              (thin-sheet limit, self-inductance neglected); the aluminium
              track under the magnet at h = z0, t = eddy_wall_thickness.
sensor_tau    1 / (2 pi 3.3 kHz), paper 001 §3.
"""
import math

import numpy as np

from sim_plant import layout as L
from sim_plant.dynamics import N_FORCE_ROWS
from sim_plant.integrator import N_WORK
from sim_plant.magnetics import MU0, MU0_OVER_2PI, wire_pair_wrench
from sim_plant.rng import new_rng
from sim_plant.scenario import event_table

MAGNETICS = ("per_stage", "per_step")   # sim.magnetics; its index is clock[3]


def _lift_per_amp(x_wire, z_wire, dipole):
    """Vertical force on a centred magnet from a wire pair (+-x_wire, -z_wire), per ampere."""
    _, fz, _, _, _ = wire_pair_wrench(0.0, 0.0, 0.0, 0.0, dipole, x_wire, -z_wire, -1.0)
    return MU0_OVER_2PI * fz


def _coil_inductance(turns, length, spacing, wire_d):
    r_bundle = wire_d * math.sqrt(turns / math.pi)
    gmr = r_bundle * math.exp(-0.25)
    return MU0 * turns ** 2 * length / math.pi * math.log(spacing / gmr)


def derive(plant):
    """All stage parameters as {name: (value, unit, how)} from the plant config."""
    c = plant
    out = {}

    def put(name, value, unit, how):
        out[name] = (value, unit, how)

    size_x, size_y, size_z = c["carrier_size"]
    m = c["carrier_mass"]
    put("carrier_mass", m, "kg", "Table I")
    put("mass", m + c["payload_mass"], "kg", "carrier + payload")
    put("Ix", m * (size_y ** 2 + size_z ** 2) / 12.0, "kg m^2", "box, about x")
    put("Iy", m * (size_x ** 2 + size_z ** 2) / 12.0, "kg m^2", "box, about y")
    put("Iz", m * (size_x ** 2 + size_y ** 2) / 12.0, "kg m^2", "box, about z")
    mv = c["magnet_size"]
    dipole = c["magnet_br"] * mv[0] * mv[1] * mv[2] / MU0
    put("dipole", dipole, "A m^2", "Br V / mu0")

    lift = _lift_per_amp(c["xp"], c["zp"], dipole)
    if c["rubber_current"] is None:
        ip = m * c["gravity"] / (4.0 * lift)
        how = "force balance: 4 Ip Fz1 = m g at the nominal gap"
    else:
        ip, how = c["rubber_current"], "config"
    put("rubber_current", ip, "A", how)
    put("rubber_height_implied", ip * MU0 / c["rubber_br"], "m", "Ip mu0 / Br_rubber (check, not used)")

    d = c["wire_diameter"]
    ohm_per_m = c["copper_resistivity"] / (math.pi * d * d / 4.0)
    length = c["track_length"]
    lev_turn = 2.0 * (length + 2.0 * c["x0"])
    stab_turn = 2.0 * (length + c["stabilizer_coil_height"])
    r_lev = ohm_per_m * c["levitator_turns"] * lev_turn
    r_stab = ohm_per_m * c["stabilizer_turns"] * stab_turn
    l_lev = _coil_inductance(c["levitator_turns"], length, 2.0 * c["x0"], d)
    l_stab = _coil_inductance(c["stabilizer_turns"], length, c["stabilizer_coil_height"], d)
    coils_in_series = (4, 4, 2, 1, 1)      # I1, I2, IA, IC, ID
    per_coil_r = (r_stab, r_stab, r_lev, r_lev, r_lev)
    per_coil_l = (l_stab, l_stab, l_lev, l_lev, l_lev)
    for i, name in enumerate(L.COIL_NAMES):
        if c["coil_resistance"] is None:
            put(f"R_{name}", coils_in_series[i] * per_coil_r[i], "ohm",
                f"{coils_in_series[i]} coil(s) of 0.5 mm Cu in series")
        else:
            put(f"R_{name}", c["coil_resistance"][i], "ohm", "config")
        if c["coil_inductance"] is None:
            put(f"L_{name}", coils_in_series[i] * per_coil_l[i], "H",
                "mu0 N^2 l / pi ln(s / GMR) per coil")
        else:
            put(f"L_{name}", c["coil_inductance"][i], "H", "config")
        put(f"tau_{name}", out[f"L_{name}"][0] / out[f"R_{name}"][0], "s", "L / R")

    put("lev_force_per_amp", c["levitator_turns"] * _lift_per_amp(c["x0"], c["z0"], dipole),
        "N/A", "lift on one centred magnet per ampere of its levitator")
    fx_stab, _, _, _, _ = wire_pair_wrench(0.0, 0.0, 0.0, 0.0, dipole, c["xs"], 0.0, 1.0)
    put("stab_force_per_amp", -MU0_OVER_2PI * c["stabilizer_turns"] * fx_stab,
        "N/A", "lateral force on one centred magnet per ampere of its stabilizer")

    if c["eddy_damping"] is None:
        h = c["z0"]
        ce = c["eddy_conductivity"] * c["eddy_wall_thickness"] * 3.0 * MU0 ** 2 * dipole ** 2 / (64.0 * math.pi * h ** 4)
        put("eddy_damping", ce, "N s/m", "thin sheet at h = z0: sigma t 3 mu0^2 u^2 / (64 pi h^4)")
    else:
        put("eddy_damping", c["eddy_damping"], "N s/m", "config")
    put("sensor_tau", 1.0 / (2.0 * math.pi * c["sensor_bandwidth_hz"]), "s", "1 / (2 pi f_bw)")
    return out


def parameter_vector(plant, derived):
    """The float64 parameter array the kernels read (sim_plant.layout)."""
    c = plant
    p = np.zeros(L.N_PARAM)
    v = {k: val for k, (val, _, _) in derived.items()}
    p[L.P_MASS] = v["mass"]
    p[L.P_CARRIER_MASS] = v["carrier_mass"]
    p[L.P_IX], p[L.P_IY], p[L.P_IZ] = v["Ix"], v["Iy"], v["Iz"]
    p[L.P_GRAVITY] = c["gravity"]
    p[L.P_DIPOLE] = v["dipole"]
    p[L.P_A], p[L.P_B1], p[L.P_B2] = c["a"], c["b1"], c["b2"]
    p[L.P_X0], p[L.P_Z0], p[L.P_XP], p[L.P_ZP], p[L.P_XS] = c["x0"], c["z0"], c["xp"], c["zp"], c["xs"]
    p[L.P_RUBBER_CURRENT] = v["rubber_current"]
    p[L.P_LEV_TURNS], p[L.P_STAB_TURNS] = c["levitator_turns"], c["stabilizer_turns"]
    p[L.P_AMP_GAIN], p[L.P_AMP_CLAMP] = c["amplifier_gain"], c["amplifier_clamp"]
    p[L.P_EDDY_DAMPING] = v["eddy_damping"]
    p[L.P_BACK_EMF] = 1.0 if c["back_emf"] else 0.0
    p[L.P_STOP_LATERAL], p[L.P_STOP_VERTICAL] = c["stop_lateral"], c["stop_vertical"]
    p[L.P_STOP_STIFFNESS], p[L.P_STOP_DAMPING] = c["stop_stiffness"], c["stop_damping"]
    p[L.P_SENSOR_AS], p[L.P_SENSOR_BS] = c["sensor_as"], c["sensor_bs"]
    p[L.P_SENSOR_TAU] = v["sensor_tau"]
    fv = c["floor_vibration"]
    p[L.P_FLOOR_AMP_X], p[L.P_FLOOR_AMP_Z], p[L.P_FLOOR_FREQ] = fv["amplitude_x"], fv["amplitude_z"], fv["frequency_hz"]
    for i, name in enumerate(L.COIL_NAMES):
        p[L.P_R + i] = v[f"R_{name}"]
        p[L.P_L + i] = v[f"L_{name}"]
        p[L.P_RDRIFT_T0 + i] = np.inf
    p[L.P_SENSOR_GAIN] = c["sensor_gain"]
    p[L.P_SENSOR_GAP0] = c["sensor_gap0"]
    p[L.P_SENSOR_RANGE] = c["sensor_range"]
    p[L.P_SENSOR_NOISE] = c["sensor_noise"]
    p[L.P_CURMON_GAIN] = c["current_monitor_gain"]
    p[L.P_CURMON_NOISE] = c["current_monitor_noise"]
    p[L.P_SENSOR_OFFSET:L.P_SENSOR_OFFSET + 5] = c["sensor_offsets"]
    p[L.P_COIL_OPEN_END:L.P_COIL_OPEN_END + 5] = -1.0        # no injected faults
    p[L.P_AMP_LIMIT:L.P_AMP_LIMIT + 5] = np.inf
    p[L.P_ADC_GLITCH] = -1.0
    return p


def initial_state(plant, p):
    """State at rest at the configured initial pose, coils off, sensors settled."""
    from sim_plant.dynamics import sensor_displacements
    x = np.zeros(L.N_STATE)
    for i, name in enumerate(L.DOF_NAMES):
        x[i] = plant["initial"][name]
    h = np.zeros(5)
    sensor_displacements(x, p, h)
    x[L.SENS:L.SENS + 5] = h
    return x


def build_stage(plant, rate_hz, substeps, seed, events, magnetics="per_stage"):
    """The stage tuple (see sim_plant.stage) and the derived-parameter table.
    magnetics: "per_stage" evaluates the magnetic forces at every RK4 stage,
    "per_step" once per step (sim_plant.integrator.rk4_step)."""
    if magnetics not in MAGNETICS:
        raise ValueError(f"sim.magnetics must be one of {', '.join(MAGNETICS)}, got {magnetics!r}")
    derived = derive(plant)
    p = parameter_vector(plant, derived)
    x = initial_state(plant, p)
    clock = np.array([0.0, 1.0 / (rate_hz * substeps), 0.0, float(MAGNETICS.index(magnetics))])
    stage = (x, p, clock, event_table(events), np.zeros(1, dtype=np.int64), new_rng(seed),
             np.zeros((N_WORK, L.N_STATE)), np.zeros((N_FORCE_ROWS, 5)))
    return stage, derived
