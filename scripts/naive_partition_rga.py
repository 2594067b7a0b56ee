"""How coupled is the naive sensor-coil pairing?  The relative gain array (RGA) of the
coil-current -> gap-sensor map of the linearised stage, at DC and at 50 Hz.

    python scripts/naive_partition_rga.py

G(s) = H (s^2 I - s Kv - Kp)^-1 Ki: the pose's response to the five coil currents
(the current loops are fast against the mechanics; sim_plant.linearize.jacobian at
the operating point) seen through the sensor geometry H of paper 001 eq. 13.
RGA = G o (G^-1)^T.  A paired element near 1 is a loop the others barely disturb;
near 0 or negative, one that fights them (tuned alone it is stable, together not:
paper 001's finding for its first partition).  Prints the paired elements for our
naive pairing (maglevd.controllers.pid_naive.PAIRING) and for every other pairing of
the lateral sensors with the stabilizers and the vertical ones with the levitators.
"""
import itertools
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from hal.stage_names import COIL_NAMES  # noqa: E402
from maglevd.config.loader import load  # noqa: E402
from maglevd.controllers.pid_naive import PAIRING  # noqa: E402
from sim_plant.build import build_stage  # noqa: E402
from sim_plant.linearize import jacobian  # noqa: E402

SENSORS = ("h1", "h2", "h3", "h4", "h5")


def current_to_sensor(config):
    """G(s) as a function, from the linearised plant at the operating point."""
    stage, _ = build_stage(config["plant"], config["loop"]["rate_hz"], 2, 0, [])
    x = np.zeros_like(stage[0])
    a = jacobian(x, stage[1])
    kp, kv, ki = a[5:10, 0:5], a[5:10, 5:10], a[5:10, 10:15]
    a_s, b_s = config["plant"]["sensor_as"], config["plant"]["sensor_bs"]
    h = np.array([[1, -b_s, 0, 0, 0], [0, 0, 1, -a_s, 0], [1, b_s, 0, 0, 0], [0, 0, 1, a_s, b_s],
                  [0, 0, 1, a_s, -b_s]])                       # paper 001 eq. 13
    return lambda s: h @ np.linalg.solve(s * s * np.eye(5) - s * kv - kp, ki)


def paired_rga(g_of_s, pairing, f_hz):
    g = g_of_s(2j * np.pi * f_hz)
    rga = (g * np.linalg.inv(g).T).real
    return [float(rga[j, pairing[j]]) for j in range(5)]


def main():
    g = current_to_sensor(load(os.path.join(os.path.dirname(__file__), "..", "configs", "default.yaml")))
    print("paired RGA elements (1: decoupled; ~0 or < 0: the loop fights the others)")
    print(f"{'pairing':42s} {'at DC':>32s}   {'at 50 Hz':>32s}")
    pairings = []
    for lat in itertools.permutations([0, 1]):
        for vert in itertools.permutations([2, 3, 4]):
            pairings.append((lat[0], vert[0], lat[1], vert[1], vert[2]))
    for pairing in sorted(pairings, key=lambda p: p != tuple(PAIRING)):
        text = ", ".join(f"{SENSORS[j]}>{COIL_NAMES[pairing[j]]}" for j in range(5))
        dc, f50 = paired_rga(g, pairing, 0.0), paired_rga(g, pairing, 50.0)
        mark = "  <- ours (pid naive)" if pairing == tuple(PAIRING) else ""
        print(f"{text:42s} " + " ".join(f"{v:6.2f}" for v in dc) + "   " + " ".join(f"{v:6.2f}" for v in f50) + mark)


if __name__ == "__main__":
    main()
