"""Pose <-> sensor readings (paper 001 eq. 13)."""
import numpy as np

from maglevd.rt.kinematics import gaps_from_pose, geometry, pose_from_gaps
from sim_plant.build import build_stage
from sim_plant.dynamics import sensor_displacements


def test_pose_round_trips_through_the_sensor_readings(config):
    geo = geometry(config["kinematics"])
    rng = np.random.default_rng(1)
    h, back = np.zeros(5), np.zeros(5)
    for _ in range(100):
        pose = rng.uniform(-1, 1, 5) * np.array([1e-3, 1e-2, 1e-3, 1e-2, 1e-2])
        gaps_from_pose(pose, geo, h)
        pose_from_gaps(h, geo, back)
        np.testing.assert_allclose(back, pose, rtol=1e-12, atol=1e-18)


def test_the_pose_estimate_inverts_the_simulated_sensors(config):
    (x, p, *_), _ = build_stage(config["plant"], 20000.0, 2, 0, [])
    x[:5] = [3e-4, -2e-3, 1e-4, 4e-3, -1e-3]
    h, pose = np.zeros(5), np.zeros(5)
    sensor_displacements(x, p, h)
    pose_from_gaps(h, geometry(config["kinematics"]), pose)
    np.testing.assert_allclose(pose, x[:5], rtol=1e-12)
