"""Offline design of the default controller gains from the linearised plant.

What a control engineer does with an identified model: linearise the stage at
its operating point (sim_plant.linearize), read off the modal mass, stiffness
and input gain of each DOF, and place the poles.  Prints YAML for the
`controller:` section; the defaults in maglevd/config/schema.py came from this.

    python scripts/design_gains.py [--f-pid 60] [--zeta 1.0] [--beta 0.3]

PID (paper 001, pole placement): for m y'' = k y + g u with
u = kp e + ki int(e) + kd e', the closed loop is placed at
(s^2 + 2 zeta w s + w^2)(s + beta w):
    kd = m (2 zeta + beta) w / g,  kp = (m w^2 (1 + 2 zeta beta) + k) / g,  ki = m beta w^3 / g
Adaptive (paper 000): the initial estimates are the model's
b = m / g, a = k / g, D_A = -k / g, D_B = m / g, a41 = b44 * d(phi'')/dX.
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from maglevd.config.loader import defaults                         # noqa: E402
from maglevd.rt.kinematics import currents_from_modal, gaps_from_pose, geometry  # noqa: E402
from maglevd.controllers.pid_naive import PAIRING           # noqa: E402
from sim_plant import layout as L                           # noqa: E402
from sim_plant.build import build_stage                     # noqa: E402
from sim_plant.linearize import jacobian                    # noqa: E402


def modal_model(config):
    (x, p, *_), _ = build_stage(config["plant"], 20000.0, 2, 0, [])
    a = jacobian(x, p)
    accel_per_pose = a[L.VEL:L.VEL + 5, 0:5]
    accel_per_amp = a[L.VEL:L.VEL + 5, L.CUR:L.CUR + 5]
    inertia = np.array([p[L.P_MASS], p[L.P_IZ], p[L.P_MASS], p[L.P_IY], p[L.P_IX]])
    t = np.zeros((5, 5))
    for j in range(5):
        u = np.zeros(5)
        u[j] = 1.0
        currents_from_modal(u, t[:, j])
    accel_per_u = accel_per_amp @ t
    return inertia, accel_per_pose, accel_per_amp, accel_per_u


def place(m, k, g, w, zeta, beta):
    kd = m * (2 * zeta + beta) * w / g
    kp = (m * w * w * (1 + 2 * zeta * beta) + k) / g
    ki = m * beta * w ** 3 / g
    return kp, ki, kd


def naive_models(config, accel_per_pose, accel_per_amp):
    """SISO model of each naive loop: sensor j's acceleration per metre of its
    own reading and per ampere of its paired coil (others held)."""
    geo = geometry(config["kinematics"])
    c = np.zeros((5, 5))
    for i in range(5):
        pose = np.zeros(5)
        pose[i] = 1.0
        gaps_from_pose(pose, geo, c[:, i])
    c_inv = np.linalg.inv(c)
    a_h = c @ accel_per_pose @ c_inv
    b_h = c @ accel_per_amp
    return [(a_h[j, j], b_h[j, PAIRING[j]]) for j in range(5)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--f-pid", type=float, default=60.0, help="Hz, PID closed-loop pole frequency")
    ap.add_argument("--zeta", type=float, default=1.0)
    ap.add_argument("--beta", type=float, default=0.3)
    a = ap.parse_args()
    config = defaults()
    inertia, kq, b_amp, b_u = modal_model(config)
    w = 2 * math.pi * a.f_pid
    g = np.diag(b_u) * inertia
    k = np.diag(kq) * inertia
    print("# modal model: mass, stiffness (N/m or N m/rad), gain (per modal A)")
    for i, n in enumerate(L.DOF_NAMES):
        print(f"#   {n:6s} m={inertia[i]:.5g} k={k[i]:.5g} g={g[i]:.5g}")
    gains = [place(inertia[i], k[i], g[i], w, a.zeta, a.beta) for i in range(5)]
    print(f"# pole placement at {a.f_pid} Hz, zeta {a.zeta}, beta {a.beta}")
    print("controller:\n  pid:\n    kinematic:")
    for j, name in enumerate(("kp", "ki", "kd")):
        print(f"      {name}: [{', '.join(f'{gg[j]:.5g}' for gg in gains)}]")
    naive = naive_models(config, kq, b_amp)
    ng = [place(1.0, ah, bh, w, a.zeta, a.beta) for ah, bh in naive]
    print("    naive:")
    for j, name in enumerate(("kp", "ki", "kd")):
        print(f"      {name}: [{', '.join(f'{gg[j]:.5g}' for gg in ng)}]")
    b = inertia / g
    print("  adaptive:\n    initial:            # the nominal model")
    print(f"      a11: {k[0] / g[0]:.5g}\n      b11: {b[0]:.5g}\n      a22: {k[1] / g[1]:.5g}\n      b22: {b[1]:.5g}")
    for i, n in zip((2, 3, 4), ("Z", "phi", "psi")):
        print(f"      DA_{n}: {-k[i] / g[i]:.5g}\n      DB_{n}: {b[i]:.5g}")
    print(f"      a41: {b[3] * kq[3, 0]:.5g}\n      a42: {b[3] * kq[3, 1]:.5g}")


if __name__ == "__main__":
    main()
