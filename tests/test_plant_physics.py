"""The nonlinear plant against the papers' qualitative facts (paper 000 §II-C, paper 001 §2)."""
import numpy as np

from sim_plant import layout as L
from sim_plant.build import build_stage
from sim_plant.dynamics import generalized_forces
from sim_plant.dynamics import N_FORCE_ROWS
from sim_plant.linearize import dof_eigenvalues, jacobian
from tests.conftest import run_rows


def _stage(config, **plant):
    config["plant"].update(plant)
    stage, derived = build_stage(config["plant"], 20000.0, 2, 0, [])
    return stage, derived


def test_equilibrium_carries_gravity_at_nominal_gap(config):
    (x, p, *_), _ = _stage(config)
    q = np.zeros((N_FORCE_ROWS, 5))
    generalized_forces(x, p, q)
    weight = p[L.P_MASS] * p[L.P_GRAVITY]
    assert np.abs(q[0]).max() < 1e-9 * weight


def test_lateral_unstable_vertical_stable_lightly_damped(config):
    (x, p, *_), _ = _stage(config)
    eig = dof_eigenvalues(jacobian(x, p))
    for dof in ("X", "theta"):
        assert np.any((eig[dof].real > 1.0) & (np.abs(eig[dof].imag) < 1e-6)), (dof, eig[dof])
    for dof in ("Z", "phi", "psi"):
        w = eig[dof]
        assert len(w) >= 2 and np.all(w.real < 0), (dof, w)
        zeta = -w.real / np.abs(w)
        assert np.all(zeta < 0.2), (dof, zeta)      # lightly damped: eddy currents only


def test_centred_carrier_feels_no_lateral_force_or_yaw_torque(config):
    (x, p, *_), _ = _stage(config)
    q = np.zeros((N_FORCE_ROWS, 5))
    # heave and pitch keep the stage's left-right mirror symmetry; roll tilts the
    # dipoles and rightly pushes sideways, so it is not among these poses
    for pose in ([0, 0, 0, 0, 0], [0, 0, 2e-4, 0, 0], [0, 0, 0, 0, 3e-3], [0, 0, -3e-4, 0, -2e-3]):
        x[:5] = pose
        generalized_forces(x, p, q)
        weight = p[L.P_MASS] * p[L.P_GRAVITY]
        assert abs(q[0, L.X]) < 1e-12 * weight
        assert abs(q[0, L.THETA]) < 1e-12 * weight
        # equal levitator currents lift symmetrically: no lateral force per ampere either
        assert abs(q[1 + L.IA, L.X]) < 1e-12 and abs(q[1 + L.IA, L.THETA]) < 1e-12
        assert abs(q[1 + L.IC, L.X] + q[1 + L.ID, L.X]) < 1e-12


def test_stabilizers_move_x_and_theta_levitators_move_vertical(config):
    (x, p, *_), _ = _stage(config)
    q = np.zeros((N_FORCE_ROWS, 5))
    generalized_forces(x, p, q)
    g = q[1:6]                      # per ampere, rows I1, I2, IA, IC, ID
    assert g[L.I1, L.X] > 0 and g[L.I2, L.X] > 0                   # paper 000 eq. 2.25: 2 K (I1 + I2)
    assert np.sign(g[L.I1, L.THETA]) == -np.sign(g[L.I2, L.THETA])  # yaw from I1 - I2
    assert g[L.IA, L.Z] > 0 and g[L.IC, L.Z] > 0 and g[L.ID, L.Z] > 0
    assert np.sign(g[L.IC, L.PHI]) == -np.sign(g[L.ID, L.PHI])      # roll from IC - ID (eq. 3.2, u4)
    assert abs(g[L.IA, L.PHI]) < 1e-12                              # IA = IB lifts A and B alike
    assert np.sign(g[L.IA, L.PSI]) == -np.sign(g[L.IC, L.PSI])      # pitch from front vs rear (u5)


def test_open_loop_x_runs_to_its_stop_while_z_stays_bounded(config):
    config["plant"]["initial"]["X"] = 1e-5
    rows, loop = run_rows(config, 20000)           # 1 s
    truth = rows[:, loop.layout.aux]
    assert np.all(np.isfinite(rows))
    x_end = truth[-2000:, L.X]
    stop = config["plant"]["stop_lateral"]
    assert np.all(np.abs(x_end) > 0.98 * stop) and np.all(np.abs(x_end) < 1.02 * stop)
    assert np.abs(truth[:, L.Z]).max() < config["plant"]["stop_vertical"]
    assert np.abs(truth[-2000:, 5 + L.X]).max() < 1e-3      # resting, not bouncing


def test_unstable_run_from_the_worst_corner_ends_on_stops_without_nan(config):
    config["plant"]["initial"].update(X=-9e-4, theta=1e-2, Z=9e-4, phi=-1e-2, psi=1e-2)
    rows, loop = run_rows(config, 20000)
    assert np.all(np.isfinite(rows))
    truth = rows[:, loop.layout.aux]
    assert np.abs(truth[:, :5]).max() < 0.05


def test_payload_sags_the_carrier_on_its_passive_stiffness(config):
    config["sim"]["events"] = [{"t": 0.0, "kind": "payload_step", "channel": 0, "value": 0.05}]
    rows, loop = run_rows(config, 20000)
    z = rows[:, loop.layout.aux][:, L.Z]
    # 0.05 kg g over four magnets' vertical stiffness, a fraction of a millimetre
    assert -1e-3 < z[-4000:].mean() < -1e-4
