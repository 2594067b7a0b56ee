"""The fastest settling the coils allow in every DOF at once (sim_plant/fastest_settle.py):
with the other DOFs held still and no band it is sim_plant.fastest_move's bang-bang
move, found by a different method; its plan keeps every coil within its limits."""
import numpy as np
import pytest

from maglevd.config.loader import load
from sim_plant.fastest_move import fastest_vertical_move
from sim_plant.fastest_settle import fastest_settle
from tests.conftest import REPO


def test_z_alone_with_the_rest_held_still_is_the_bang_bang_move_and_the_plan_keeps_the_limits():
    config = load(f"{REPO}/configs/table2.yaml")
    plant, cl = config["plant"], config["controller"]["current_loop"]
    z0, payload, dt = plant["initial"]["Z"], 0.4, 2e-3             # coarse steps: 2 s instead of 9
    z_only = dict(plant, initial=dict(X=0.0, theta=0.0, Z=z0, phi=0.0, psi=0.0))
    drive_v = cl["clamp_v"] * cl["amplifier_gain"]
    t, residual, (pose, _, currents) = fastest_settle(
        z_only, cl["current_limit"], drive_v, cl["coil_inductance"], payload, dofs=("Z",), band_fraction=0.0,
        still=("X", "theta", "phi", "psi"), dt=dt, tolerance=dt)
    bang_bang = fastest_vertical_move(plant, cl["current_limit"], payload, z0)
    assert t == pytest.approx(bang_bang, abs=2.5e-3), (t, bang_bang)       # 53.9 ms against 55.3 ms
    assert residual < 0.05                                                 # m/s^2: the plan is the plant's
    assert np.all(np.abs(currents) <= np.array(cl["current_limit"]) + 1e-9)
    slew = np.abs(np.diff(currents, axis=0)).max(axis=0)
    assert np.all(slew <= drive_v / np.array(cl["coil_inductance"]) * dt + 1e-9)
    assert abs(pose[-1, 2]) <= 1e-7 and np.all(np.abs(pose[:, [0, 1, 3, 4]]) <= [1e-6, 1e-5, 1e-5, 1e-5])
    # IA at its limit is what sets the pace at 0.40 kg (it lifts two magnets)
    assert np.isclose(np.abs(currents[:, 2]).max(), cl["current_limit"][2])
