"""A controller given sim_plant.fastest_settle's plan as its reference: how much
of the time-optimal move's speed a feedback loop keeps, from the Table II
offsets with a payload (docs/controllers.md, "What the Table II offsets allow with a payload").

    python scripts/track_plan.py --controller pid --payload 0.4

The plan's Z and psi (the DOFs it settles) are the reference, set sample by
sample between one-sample lockstep calls (their ramps off, and the move's
goal set with them, so the other DOFs' ramps run on as they would: a changed
offset alone would restart every DOF's move).  After the plan's settling time the reference is
the setpoint.  An experiment, not a feature: the plan needs the payload before
the release, which a controller learns only afterwards.
"""
import argparse
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from hal.backends import make_card  # noqa: E402
from maglevd.config.loader import load  # noqa: E402
from maglevd.controllers.layout import COMMON_GAINS, COMMON_STATE  # noqa: E402
from maglevd.controllers.reference import M_GOAL  # noqa: E402
from maglevd.rt.wiring import make_loop  # noqa: E402
from maglevd.tools.metrics import overshoot, settling_time  # noqa: E402
from sim_plant.fastest_settle import fastest_settle  # noqa: E402
from sim_plant.layout import DOF_NAMES  # noqa: E402

TRACKED = ("Z", "psi")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="pid", choices=("pid", "adaptive"))
    ap.add_argument("--payload", type=float, default=0.4, help="kg")
    ap.add_argument("--duration", type=float, default=0.3, help="s simulated")
    a = ap.parse_args()
    sets = [f"controller.type={a.controller}", f"plant.payload_mass={a.payload}"]
    config = load(os.path.join(REPO, "configs", "table2.yaml"), sets)
    cl = config["controller"]["current_loop"]
    found = fastest_settle(config["plant"], cl["current_limit"], cl["clamp_v"] * cl["amplifier_gain"],
                           cl["coil_inductance"], a.payload)
    if found is None:
        raise SystemExit(f"track_plan: no move settles Z and psi with {a.payload} kg")
    t_plan, _, (plan_pose, _, _) = found
    x0 = np.array([config["plant"]["initial"][name] for name in DOF_NAMES])
    t_steps = np.r_[0.0, np.arange(1, len(plan_pose) + 1) * 1e-3]       # fastest_settle's 1 ms steps
    plan_pose = np.vstack([x0, plan_pose])
    config = load(os.path.join(REPO, "configs", "table2.yaml"),
                  sets + [f"controller.reference_rate.{name}=0.0" for name in TRACKED])
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    rate = config["loop"]["rate_hz"]
    n = int(round(a.duration * rate))
    ref = loop.ctrl[0][COMMON_GAINS.slice("ref")]
    goal = loop.ctrl[1][COMMON_STATE.offset("ref_move") + M_GOAL:][:5]
    rows, one = np.zeros((n, loop.layout.width)), np.zeros((1, loop.layout.width))
    tracked = [DOF_NAMES.index(name) for name in TRACKED]
    for k in range(n):
        t = k / rate
        for d in tracked:
            ref[d] = np.interp(t, t_steps, plan_pose[:, d]) if t < t_plan else 0.0
            if k > 0:
                goal[d] = ref[d]
        loop.entry.run_lockstep(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, rate, k, one)
        rows[k] = one[0]
    t, pose = rows[:, 0], rows[:, loop.layout.aux][:, :5]            # the simulated stage's true pose
    print(f"{a.controller} {a.payload:.2f} kg, fastest_settle's plan ({t_plan * 1e3:.1f} ms) as the "
          f"{' and '.join(TRACKED)} reference; true pose, 2 % settling s and overshoot (mm or mrad):")
    for d, name in enumerate(DOF_NAMES):
        print(f"  {name:6s} {settling_time(t, pose[:, d], 0.02):7.4f}  {overshoot(pose[:, d])[0] * 1e3:7.4f}")


if __name__ == "__main__":
    main()
