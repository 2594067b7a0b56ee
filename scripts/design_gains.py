"""Offline design of the default controller gains from the linearised plant.

What a control engineer does with an identified model: linearise the stage at
its operating point (sim_plant.linearize), read off the modal mass, stiffness
and input gain of each DOF, and place the poles.  Prints YAML for the
`controller:` section and, with --write, writes the generated module
maglevd/controllers/default_gains.py that maglevd/controllers/schema.py reads.

    python scripts/design_gains.py [--f-pid 60] [--zeta 1.0] [--beta 0.3]
    python scripts/design_gains.py --write     # regenerate default_gains.py
    python scripts/design_gains.py --check     # exit 1 if it is out of date
    python scripts/design_gains.py --analyse   # margins, bandwidth, noise at rest of the shipped designs
    python scripts/design_gains.py --lqr 66    # the kinematic PID from a discrete LQR at a -3 dB target (Hz)

PID (paper 001, pole placement): for m y'' = k y + g u with
u = kp e + ki int(e) + kd e', the closed loop is placed at
(s^2 + 2 zeta w s + w^2)(s + beta w):
    kd = m (2 zeta + beta) w / g,  kp = (m w^2 (1 + 2 zeta beta) + k) / g,  ki = m beta w^3 / g
Adaptive (paper 000): the initial estimates are the model's
b = m / g, a = k / g, D_A = -k / g, D_B = m / g, a41 = b44 * d(phi'')/dX,
a42 = b44 * d(phi'')/dtheta; the rest (v, D_C's bilinear terms) start at 0.

The design reads only the `plant:` and `kinematics:` sections of the defaults,
never the controller gains, so a stale generated file does not feed back.
"""
import argparse
import difflib
import math
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from maglevd.config.loader import defaults  # noqa: E402
from maglevd.controllers.adaptive_law import ESTIMATE_NAMES  # noqa: E402
from maglevd.controllers.pid_naive import PAIRING  # noqa: E402
from maglevd.rt.kinematics import currents_from_modal, gaps_from_pose, geometry  # noqa: E402
from sim_plant import layout as L  # noqa: E402
from sim_plant.build import build_stage  # noqa: E402
from sim_plant.linearize import jacobian  # noqa: E402

OUTPUT = os.path.join("maglevd", "controllers", "default_gains.py")
DEFAULT_DESIGN = {"f_pid_hz": 60.0, "zeta": 1.0, "beta": 0.3}
GAIN_DIGITS = 5          # significant digits of the gains and estimates (as printed)
PLANT_DIGITS = 4         # significant digits of the nominal R and L
# Entries of the pose Jacobian below this fraction of its largest entry are
# central-difference round-off (e.g. d(phi'')/d(theta) ~ 6e-8 against 2.9e3;
# zero by the stage's symmetry) and are set to exactly zero.
JACOBIAN_NOISE = 1e-8


def modal_model(config):
    (x, p, *_), derived = build_stage(config["plant"], 20000.0, 2, 0, [])
    a = jacobian(x, p)
    accel_per_pose = a[L.VEL:L.VEL + 5, 0:5].copy()
    accel_per_pose[np.abs(accel_per_pose) < JACOBIAN_NOISE * np.abs(accel_per_pose).max()] = 0.0
    accel_per_amp = a[L.VEL:L.VEL + 5, L.CUR:L.CUR + 5]
    inertia = np.array([p[L.P_MASS], p[L.P_IZ], p[L.P_MASS], p[L.P_IY], p[L.P_IX]])
    t = np.zeros((5, 5))
    for j in range(5):
        u = np.zeros(5)
        u[j] = 1.0
        currents_from_modal(u, t[:, j])
    accel_per_u = accel_per_amp @ t
    return inertia, accel_per_pose, accel_per_amp, accel_per_u, derived


def place(m, k, g, w, zeta, beta):
    kd = m * (2 * zeta + beta) * w / g
    kp = (m * w * w * (1 + 2 * zeta * beta) + k) / g
    ki = m * beta * w ** 3 / g
    return kp, ki, kd


def gap_matrix(config):
    """C with gaps = C pose (paper 001 eq. 13)."""
    geo = geometry(config["kinematics"])
    c = np.zeros((5, 5))
    for i in range(5):
        pose = np.zeros(5)
        pose[i] = 1.0
        gaps_from_pose(pose, geo, c[:, i])
    return c


def naive_models(config, accel_per_pose, accel_per_amp):
    """SISO model of each naive loop: sensor j's acceleration per metre of its
    own reading and per ampere of its paired coil (others held)."""
    c = gap_matrix(config)
    c_inv = np.linalg.inv(c)
    a_h = c @ accel_per_pose @ c_inv
    b_h = c @ accel_per_amp
    return [(a_h[j, j], b_h[j, PAIRING[j]]) for j in range(5)]


def pose_noise(config):
    """rms noise of each pose coordinate from the gaps' (plant.sensor_noise, all five
    sensors alike and independent) through the inverse geometry (paper 001 eq. 11-13)."""
    g = np.linalg.inv(gap_matrix(config))
    return [float(v) for v in config["plant"]["sensor_noise"] * np.sqrt((g ** 2).sum(axis=1))]


def design(config, f_pid_hz, zeta, beta):
    """Everything the script prints or writes, unrounded, as a dict."""
    inertia, kq, b_amp, b_u, derived = modal_model(config)
    w = 2 * math.pi * f_pid_hz
    g = np.diag(b_u) * inertia
    k = np.diag(kq) * inertia
    gains = [place(inertia[i], k[i], g[i], w, zeta, beta) for i in range(5)]
    naive = naive_models(config, kq, b_amp)
    ng = [place(1.0, ah, bh, w, zeta, beta) for ah, bh in naive]
    b = inertia / g
    model = {"a11": k[0] / g[0], "b11": b[0], "a22": k[1] / g[1], "b22": b[1]}
    for i, n in zip((2, 3, 4), ("Z", "phi", "psi")):
        model[f"DA_{n}"] = -k[i] / g[i]
        model[f"DB_{n}"] = b[i]
    model["a41"] = b[3] * kq[3, 0]          # D_C, phi row: the terms in X and theta
    model["a42"] = b[3] * kq[3, 1]
    # the disturbance estimates v and D_C's bilinear terms (in u1 Z, u2 phi, ...;
    # a31 a32 a43 a45..a49 a51 a52, see adaptive_law) are not in the linear model: 0
    initial = {name: float(model.get(name, 0.0)) for name in ESTIMATE_NAMES}
    return {
        "design": {"f_pid_hz": float(f_pid_hz), "zeta": float(zeta), "beta": float(beta)},
        "inertia": inertia, "stiffness": k, "input_gain": g,
        "nominal_r": [float(derived[f"R_{n}"][0]) for n in L.COIL_NAMES],
        "nominal_l": [float(derived[f"L_{n}"][0]) for n in L.COIL_NAMES],
        "pid": [[float(gg[j]) for gg in gains] for j in range(3)],
        "naive": [[float(gg[j]) for gg in ng] for j in range(3)],
        "adaptive_initial": initial,
        "observer_accel_per_pose": [float(v) for v in np.diag(kq)],
        "observer_accel_per_u": [float(v) for v in np.diag(b_u)],
        "pose_noise": pose_noise(config),
    }


def render_yaml(d):
    o = d["design"]
    lines = ["# modal model: mass, stiffness (N/m or N m/rad), gain (per modal A)"]
    for i, n in enumerate(L.DOF_NAMES):
        lines.append(f"#   {n:6s} m={d['inertia'][i]:.5g} k={d['stiffness'][i]:.5g} g={d['input_gain'][i]:.5g}")
    lines.append(f"# pole placement at {o['f_pid_hz']} Hz, zeta {o['zeta']}, beta {o['beta']}")
    lines.append("controller:\n  pid:\n    kinematic:")
    for part, key in (("kinematic", "pid"), ("naive", "naive")):
        if part == "naive":
            lines.append("    naive:")
        for j, name in enumerate(("kp", "ki", "kd")):
            lines.append(f"      {name}: [{', '.join(f'{v:.5g}' for v in d[key][j])}]")
    a = d["adaptive_initial"]
    lines.append("  adaptive:\n    initial:            # the nominal model")
    for name in ("a11", "b11", "a22", "b22", "DA_Z", "DB_Z", "DA_phi", "DB_phi", "DA_psi", "DB_psi", "a41", "a42"):
        lines.append(f"      {name}: {a[name]:.5g}")
    return "\n".join(lines) + "\n"


def _lit(v, digits):
    """v rounded to `digits` significant digits as a Python float literal."""
    if not math.isfinite(v):
        raise ValueError(f"design produced a non-finite value {v!r}")
    s = f"{v:.{digits}g}"
    if float(s) == 0.0:
        return "0.0"
    if "." not in s and "e" not in s:
        s += ".0"
    return s


def _list(values, digits):
    return "[" + ", ".join(_lit(v, digits) for v in values) + "]"


def command(design_opts, action="--write"):
    o = design_opts
    return (f"python scripts/design_gains.py {action} --f-pid {o['f_pid_hz']!r} "
            f"--zeta {o['zeta']!r} --beta {o['beta']!r}")


# unit and meaning of each adaptive initial estimate (per modal ampere)
_ESTIMATE_DOC = {
    "a11": "A/m, X: k/g", "b11": "A s^2/m, X: m/g", "v1": "A, X disturbance",
    "a22": "A/rad, theta: k/g", "b22": "A s^2/rad, theta: m/g", "v2": "A, theta disturbance",
    "DA_Z": "A/m, Z: -k/g", "DA_phi": "A/rad, phi: -k/g", "DA_psi": "A/rad, psi: -k/g",
    "DB_Z": "A s^2/m, Z: m/g", "DB_phi": "A s^2/rad, phi: m/g", "DB_psi": "A s^2/rad, psi: m/g",
    "v3": "A, Z disturbance", "v4": "A, phi disturbance", "v5": "A, psi disturbance",
    "a41": "A/m, phi per X: b44 d(phi'')/dX", "a42": "A/rad, phi per theta: b44 d(phi'')/dtheta",
}
# D_C's bilinear terms (adaptive_law: H = X, theta, u1 Z, u2 Z, u1 phi, u2 phi, u1 psi, u2 psi)
for _name, _h in (("a31", "u1 phi"), ("a32", "u2 phi"), ("a43", "u1 Z"), ("a45", "u2 Z"), ("a46", "u1 phi"),
                  ("a47", "u2 phi"), ("a48", "u1 psi"), ("a49", "u2 psi"), ("a51", "u1 phi"), ("a52", "u2 phi")):
    _row = {"3": "Z", "4": "phi", "5": "psi"}[_name[1]]
    _ESTIMATE_DOC[_name] = f"D_C, {_row} row, term in {_h}: not in the linear model"


def render_module(d):
    o = d["design"]
    a = d["adaptive_initial"]
    width = max(len(n) for n in a) + 4
    entries = []
    for name, value in a.items():
        doc = _ESTIMATE_DOC[name]
        key = f'"{name}":'
        entries.append(f"    {key.ljust(width)} {(_lit(value, GAIN_DIGITS) + ',').ljust(12)} # {doc}")
    return f'''"""Default controller gains.  GENERATED by scripts/design_gains.py: do not edit by hand.

Regenerate from the repository root with

    {command(o, "--write")}

and check that this file is up to date with ``--check`` in place of ``--write``
(tests/test_default_gains.py does).  To change the design, change the options
(or the plant defaults) and regenerate; maglevd/controllers/schema.py reads these
names as the defaults of the ``controller:`` section.

Design: the nominal plant (the ``plant:`` and ``kinematics:`` defaults)
linearised at its operating point (sim_plant.linearize.jacobian); each loop
m y'' = k y + g u is placed at (s^2 + 2 zeta w s + w^2)(s + beta w),
w = 2 pi f_pid_hz.  Rounded to {GAIN_DIGITS} significant digits, R and L to {PLANT_DIGITS}.

DESIGN            the options used: f_pid_hz (Hz), zeta, beta (dimensionless)
NOMINAL_R         coil resistance, ohm, coils I1 I2 IA IC ID, as the nominal
                  plant derives it (sim_plant.build.derive); the current
                  loops' model of R
NOMINAL_L         coil inductance, H, coils I1 I2 IA IC ID, likewise
PID_KP, PID_KI, PID_KD
                  kinematic partition: one loop per modal coordinate
                  X theta Z phi psi, in modal amperes; kp A/m (X, Z) and A/rad
                  (theta, phi, psi), ki A/(m s) and A/(rad s), kd A s/m and
                  A s/rad
NAIVE_KP, NAIVE_KI, NAIVE_KD
                  naive partition: one loop per sensor h1..h5 on its nearest
                  coil (h1->I1, h2->ID, h3->I2, h4->IA, h5->IC); kp A/m,
                  ki A/(m s), kd A s/m
OBSERVER_ACCEL_PER_POSE, OBSERVER_ACCEL_PER_U
                  the rate observer's modal model y'' = a y + b u (a = k/m in
                  1/s^2, b = g/m in m/s^2 or rad/s^2 per modal A), X theta Z phi psi
POSE_NOISE        rms noise of each pose coordinate (m, rad) from plant.sensor_noise
                  through the sensor geometry: the observer's measurement noise
ADAPTIVE_INITIAL  initial estimates of the adaptive laws (paper 000) = the
                  nominal model, per modal ampere; units and meaning per key
                  below (m modal mass or inertia, k stiffness, g input gain
                  per modal A, b = m / g); the disturbance estimates v and
                  the bilinear D_C terms start at zero
"""

DESIGN = {{"f_pid_hz": {o["f_pid_hz"]!r}, "zeta": {o["zeta"]!r}, "beta": {o["beta"]!r}}}

NOMINAL_R = {_list(d["nominal_r"], PLANT_DIGITS)}
NOMINAL_L = {_list(d["nominal_l"], PLANT_DIGITS)}

PID_KP = {_list(d["pid"][0], GAIN_DIGITS)}
PID_KI = {_list(d["pid"][1], GAIN_DIGITS)}
PID_KD = {_list(d["pid"][2], GAIN_DIGITS)}

NAIVE_KP = {_list(d["naive"][0], GAIN_DIGITS)}
NAIVE_KI = {_list(d["naive"][1], GAIN_DIGITS)}
NAIVE_KD = {_list(d["naive"][2], GAIN_DIGITS)}

OBSERVER_ACCEL_PER_POSE = {_list(d["observer_accel_per_pose"], GAIN_DIGITS)}
OBSERVER_ACCEL_PER_U = {_list(d["observer_accel_per_u"], GAIN_DIGITS)}
POSE_NOISE = {_list(d["pose_noise"], GAIN_DIGITS)}

ADAPTIVE_INITIAL = {{
''' + "\n".join(entries) + "\n}\n"


def lqr_design(config, f_hz):
    """The kinematic PID's gains per DOF from a discrete LQR (maglevd.design.lqr_pid)
    whose linear closed loop has its -3 dB point at f_hz: (kp, ki, kd, rho) lists."""
    from maglevd.design.lqr_pid import lqr_for_bandwidth
    inertia, kq, _, b_u, _ = modal_model(config)
    dt = 1.0 / config["loop"]["rate_hz"]
    out = [lqr_for_bandwidth(inertia[i], np.diag(kq)[i] * inertia[i], np.diag(b_u)[i] * inertia[i], dt, f_hz)
           for i in range(5)]
    return [[float(o[j]) for o in out] for j in range(4)]


def render_lqr_yaml(f_hz, gains):
    kp, ki, kd, rho = gains
    return (f"# python scripts/design_gains.py --lqr {f_hz:g}: discrete LQR on [int y, y, y'], Q = diag(w_i^2, 1, 0),\n"
            f"# R = rho per DOF (X theta Z phi psi): {', '.join(f'{r:.3g}' for r in rho)}\n"
            "controller:\n  pid:\n    kinematic:\n"
            f"      kp: {_list(kp, 5)}\n      ki: {_list(ki, 5)}\n      kd: {_list(kd, 5)}\n")


def generate(f_pid_hz=DEFAULT_DESIGN["f_pid_hz"], zeta=DEFAULT_DESIGN["zeta"], beta=DEFAULT_DESIGN["beta"]):
    """The text of the generated module for these design options."""
    return render_module(design(defaults(), f_pid_hz, zeta, beta))


def print_analysis(config, label):
    """The linear-model figures of the config's kinematic PID (maglevd.design.modal_loop):
    per DOF the margins broken at the plant input, the -3 dB bandwidth and the rms
    modal command from the sensor noise; per coil the predicted rms amplifier volts at rest."""
    import warnings
    from maglevd.design.modal_loop import pid_design_figures
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loops, volts = pid_design_figures(config)
    c = config["controller"]
    rates = (f"observer {c['observer']['bandwidth_hz'][0]:g} Hz" if c["rates"] == "observer"
             else f"velocity filter {c['velocity_filter']['frequency_hz']:g} Hz")
    print(f"# {label}: pid kinematic, rates from the {rates}; linear model, one loop at a time")
    print(f"#   {'DOF':6s} {'GM up dB':>9s} {'GM down dB':>11s} {'PM deg':>7s} {'-3 dB Hz':>9s} {'rms u A':>8s}")
    for name, f in zip(L.DOF_NAMES, loops):
        print(f"#   {name:6s} {f['gm_up_db']:9.1f} {f['gm_down_db']:11.1f} {f['pm_deg']:7.1f} {f['bandwidth_hz']:9.1f} "
              f"{f['rms_command']:8.4f}{'' if f['stable'] else '  UNSTABLE'}")
    print("#   predicted rms amplifier input at rest, V: "
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(L.COIL_NAMES, volts)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--f-pid", type=float, default=DEFAULT_DESIGN["f_pid_hz"],
                    help="Hz, PID closed-loop pole frequency")
    ap.add_argument("--zeta", type=float, default=DEFAULT_DESIGN["zeta"])
    ap.add_argument("--beta", type=float, default=DEFAULT_DESIGN["beta"])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help=f"also write {OUTPUT}")
    mode.add_argument("--check", action="store_true",
                      help=f"print nothing; exit 1 if {OUTPUT} differs from what --write would write")
    ap.add_argument("--output", default=os.path.join(REPO, OUTPUT), help="generated module path")
    ap.add_argument("--lqr", type=float, metavar="HZ",
                    help="print the kinematic PID's gains from a discrete LQR whose linear closed loop has its "
                         "-3 dB point at HZ (python-control dlqr; maglevd.design.lqr_pid), and nothing else")
    ap.add_argument("--analyse", action="store_true",
                    help="print the margins, bandwidth and predicted noise at rest of the default designs "
                         "(python-control, maglevd.design.modal_loop)")
    a = ap.parse_args(argv)
    if a.lqr:
        sys.stdout.write(render_lqr_yaml(a.lqr, lqr_design(defaults(), a.lqr)))
        return 0
    d = design(defaults(), a.f_pid, a.zeta, a.beta)
    text = render_module(d)
    if a.check:
        try:
            with open(a.output, encoding="utf-8") as f:
                old = f.read()
        except FileNotFoundError:
            old = ""
        if old == text:
            return 0
        sys.stderr.write(f"{a.output} is out of date; regenerate with\n    {command(d['design'])}\n")
        sys.stderr.writelines(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                                   "committed", "generated"))
        return 1
    sys.stdout.write(render_yaml(d))
    if a.analyse:
        from maglevd.config.loader import load
        config = defaults()
        config["controller"]["rates"] = "filter"
        print_analysis(config, "defaults with the round-one velocity filter")
        print_analysis(defaults(), "defaults")
        print_analysis(load(os.path.join(REPO, "configs", "pid_fast.yaml")), "configs/pid_fast.yaml")
        print_analysis(load(os.path.join(REPO, "configs", "pid_lqr.yaml")), "configs/pid_lqr.yaml")
    if a.write:
        with open(a.output, "w", encoding="utf-8") as f:
            f.write(text)
        sys.stderr.write(f"wrote {a.output}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
