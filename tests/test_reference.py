"""The reference's moves (maglevd/controllers/reference.py): a ramp that cruises at
its rate and, with a deceleration, arrives at rest; coordinated DOFs that arrive
together; a change of the offsets mid-move; and the PID's integrator held while a
DOF's reference moves."""
import numpy as np
import pytest

from maglevd.controllers.reference import M_GOAL, N_MOVE, profile, reference

DT = 5e-5
RATE = np.array([0.0, 0.0, 0.025, 0.15, 0.15])
NO_EXC = np.array([-1.0, 0, 0, 1, 1, 0, 1])


def _run(ref0, pose0, n, decel, sync, compiled=True, change=None, accel=(0.0,) * 5):
    """The reference over n samples from a carrier at pose0; change: (sample, new ref0)."""
    fn = reference if compiled else reference.py_func
    ref, move, out = np.zeros(5), np.zeros(N_MOVE), np.zeros((n, 5))
    ref0 = np.array(ref0, dtype=float)
    for k in range(n):
        if change is not None and k == change[0]:
            ref0 = np.array(change[1], dtype=float)
        fn(k * DT, ref0, NO_EXC, ref, RATE, sync, np.array(accel, dtype=float), decel, DT, k > 0,
           np.array(pose0, dtype=float), move)
        out[k] = ref
    return out, move


@pytest.mark.parametrize("accel, decel", [(0.0, 0.0), (0.0, 0.4), (0.0, 1.0), (0.3, 0.6), (0.5, 0.0), (1.0, 0.0)])
def test_the_profile_runs_from_0_to_1_monotonically_and_cruises_at_the_rate(accel, decel):
    tau = np.linspace(0.0, 1.2, 2401)
    f = np.array([profile(x, accel, decel) for x in tau])
    assert f[0] == 0.0 and f[-1] == 1.0 and np.all(np.diff(f) >= -1e-15)
    speed = np.diff(f) / np.diff(tau)
    cruise = 1.0 / (1.0 - 0.5 * accel - 0.5 * decel)                      # the area is 1
    assert speed.max() == pytest.approx(cruise, rel=2e-3)
    if accel == 0.0:
        assert speed[0] == pytest.approx(cruise, rel=1e-3)                 # off at full speed
    else:
        assert speed[0] < 0.01 * cruise                                    # off from rest
    if decel > 0.0:
        assert speed[np.searchsorted(tau, 1.0) - 2] < 0.01 * cruise           # at rest when it arrives
    assert np.array_equal(f, [profile.py_func(x, accel, decel) for x in tau])


def test_a_ramp_with_acceleration_starts_from_rest_and_takes_its_share_longer():
    pose0 = [0.0, 0.0, 4.5e-4, 3.5e-3, 0.0]
    out, _ = _run([0.0] * 5, pose0, 1600, 0.4, False, accel=(0.0, 0.0, 0.3, 0.0, 0.0))
    z, phi = out[:, 2], out[:, 3]
    step = -np.diff(z)
    assert step[0] < 0.05 * RATE[2] * DT                                   # no kick at the release
    assert step.max() == pytest.approx(RATE[2] * DT, rel=1e-3)             # then the cruise at 25 mm/s
    arrive = np.nonzero(z == 0.0)[0][0]
    assert arrive * DT == pytest.approx(4.5e-4 / 0.025 / (1 - 0.15 - 0.2), abs=2 * DT)
    assert -np.diff(phi)[0] == pytest.approx(RATE[3] * DT, rel=1e-9)         # phi: no share, off at its rate
    for sync in (False, True):
        a, _ = _run([0.0] * 5, pose0, 900, 0.4, sync, accel=(0.0, 0.0, 0.3, 0.1, 0.0))
        b, _ = _run([0.0] * 5, pose0, 900, 0.4, sync, accel=(0.0, 0.0, 0.3, 0.1, 0.0), compiled=False)
        assert np.array_equal(a, b)


def test_a_ramp_with_deceleration_cruises_at_its_rate_and_arrives_at_rest_on_time():
    pose0 = [5e-4, 5e-3, 4.5e-4, 3.5e-3, 3.35e-3]
    out, _ = _run([0.0] * 5, pose0, 1200, 0.4, False)
    assert np.array_equal(out[:, :2], np.zeros((1200, 2)))                  # X, theta: no rate, a step
    z = out[:, 2]
    assert z[0] == pose0[2] and z[-1] == 0.0
    assert -np.diff(z)[:50].max() == pytest.approx(RATE[2] * DT, rel=1e-9)  # the cruise at 25 mm/s
    arrive = np.nonzero(z == 0.0)[0][0]
    assert arrive * DT == pytest.approx(4.5e-4 / 0.025 / 0.8, abs=2 * DT)  # 18 ms, 25 % longer
    assert -np.diff(z)[arrive - 3] < 0.05 * RATE[2] * DT                    # at rest as it arrives
    plain, _ = _run([0.0] * 5, pose0, 1200, 0.0, False)
    assert np.nonzero(plain[:, 2] == 0.0)[0][0] * DT == pytest.approx(0.018, abs=2 * DT)


def test_coordinated_dofs_arrive_together_each_on_a_straight_line():
    pose0 = [0.0, 0.0, 4.5e-4, 3.5e-3, 3.35e-3]
    out, _ = _run([0.0] * 5, pose0, 1200, 0.4, True)
    arrive = [np.nonzero(out[:, d] == 0.0)[0][0] for d in (2, 3, 4)]
    assert max(arrive) - min(arrive) <= 1
    frac = out[1:arrive[0], 2:5] / np.array(pose0[2:5])                    # the same fraction done on each
    assert np.allclose(frac, frac[:, :1], rtol=1e-9, atol=1e-12)
    own, _ = _run([0.0] * 5, pose0, 1200, 0.4, False)
    assert np.nonzero(own[:, 2] == 0.0)[0][0] < arrive[0] - 100            # alone, Z would be 6 ms early


def test_a_new_offset_mid_move_starts_a_new_move_from_where_the_reference_is():
    pose0 = [0.0, 0.0, 4.5e-4, 0.0, 0.0]
    out, move = _run([0.0] * 5, pose0, 1600, 0.4, False, change=(200, [0.0, 0.0, 1e-4, 0.0, 0.0]))
    assert np.all(np.abs(np.diff(out[:, 2])) <= RATE[2] * DT * (1 + 1e-9))  # no jump at the change
    assert out[-1, 2] == 1e-4 and move[M_GOAL + 2] == 1e-4


def test_compiled_and_plain_python_give_the_same_reference():
    pose0 = [5e-4, 5e-3, 4.5e-4, 3.5e-3, 3.35e-3]
    for sync in (False, True):
        a, _ = _run([0.0] * 5, pose0, 800, 0.4, sync)
        b, _ = _run([0.0] * 5, pose0, 800, 0.4, sync, compiled=False)
        assert np.array_equal(a, b)


def test_the_pid_holds_a_held_dofs_integrator_while_its_reference_moves():
    """phi's integrator (held by default) stays at 0 through the soft start from the
    Table II offsets and integrates once phi's reference has arrived; Z's runs all along."""
    from maglevd.config.loader import load
    from maglevd.controllers.layout import COMMON_STATE
    from maglevd.controllers.pid_kinematic import S_INTEGRATOR
    from tests.conftest import REPO, run_rows
    config = load(f"{REPO}/configs/table2.yaml", ["controller.type=pid"])
    rows, loop = run_rows(config, 2000)
    ctrl = rows[:, loop.layout.ctrl]
    ref_phi, z_phi, z_z = ctrl[:, COMMON_STATE.offset("ref") + 3], ctrl[:, S_INTEGRATOR + 3], ctrl[:, S_INTEGRATOR + 2]
    moving = np.nonzero(ref_phi != 0.0)[0]
    assert len(moving) > 400                                               # about 29 ms of ramp
    assert np.all(z_phi[:moving[-1]] == 0.0)
    assert np.any(z_phi[moving[-1] + 2:] != 0.0)
    assert np.any(z_z[:moving[-1]] != 0.0)


def test_an_excitation_is_not_a_move_the_held_integrator_runs():
    """With a chirp on phi (the closed-loop frequency response) phi's reference is
    never at the move's goal, but its integrator must run: the measured loop is
    the designed one."""
    from maglevd.config.loader import load
    from maglevd.controllers.pid_kinematic import S_INTEGRATOR
    from tests.conftest import REPO, run_rows
    config = load(f"{REPO}/configs/default.yaml", ["controller.type=pid", "controller.excitation.dof=phi",
                                                    "controller.excitation.start=0.0", "plant.sensor_noise=0.0"])
    rows, loop = run_rows(config, 2000)
    assert np.any(rows[:, loop.layout.ctrl][1000:, S_INTEGRATOR + 3] != 0.0)


def test_a_null_rate_is_the_controllers_own_and_every_bank_slot_keeps_its_own():
    """controller.reference_rate.X, .Z and .psi default to null: the kinematic PID ramps X
    at 0.03 m/s, Z at 0.021 m/s and psi at 0.12 rad/s, the adaptive law Z at 0.016 m/s and
    psi at 0.18 rad/s, the others the common rates; a number set in the config is every
    controller's."""
    from maglevd.config.loader import apply_override, defaults
    from maglevd.controllers import adaptive, bank, pid_kinematic, pid_naive
    from maglevd.controllers.layout import COMMON_GAINS
    from maglevd.controllers.registry import reference_rates
    from maglevd.controllers.table import CONTROLLERS
    config = defaults()
    assert reference_rates(config, pid_kinematic) == [0.03, 0.0, 0.021, 0.15, 0.12]
    assert reference_rates(config, adaptive) == [0.0, 0.0, 0.016, 0.15, 0.18]
    assert reference_rates(config, pid_naive) == [0.0, 0.0, 0.0225, 0.15, 0.15]
    gains, _ = bank.make_bank_arrays(config)
    for module in (pid_kinematic, adaptive):
        k = next(i for i, c in enumerate(CONTROLLERS) if c.module_name == module.__name__)
        slot = gains[bank.G_BOUNDS[k]:bank.G_BOUNDS[k + 1]]
        assert list(slot[COMMON_GAINS.slice("ref_rate")]) == reference_rates(config, module)
    apply_override(config, "controller.reference_rate.X", 0.08, "test")
    apply_override(config, "controller.reference_rate.psi", 0.0, "test")
    assert reference_rates(config, pid_kinematic)[0] == reference_rates(config, adaptive)[0] == 0.08
    assert reference_rates(config, adaptive)[4] == 0.0


def test_the_report_tells_a_ramp_by_the_rates_of_every_controller_that_ran():
    """A daemon that switched from the adaptive law (X a step) to the PID (X at
    0.03 m/s): the PID's X ramp is measured from its end, as the move it is."""
    from maglevd.config.loader import defaults
    from maglevd.controllers import adaptive, pid_kinematic
    from maglevd.tools.report import transient_and_effort
    config = defaults()
    config["controller"]["type"] = "adaptive"
    n, rate = 4000, 20000.0
    t = np.arange(n) / rate
    ref = np.zeros((n, 5))
    ref[:, 0] = np.maximum(1e-4 - 0.03 * t, 0.0)             # X ramps in at the PID's rate
    pose = ref.copy()
    zeros = np.zeros((n, 5))
    steady = slice(3 * n // 4, n)
    alone = transient_and_effort(t, pose, ref, zeros, zeros, config, rate, steady, None, [adaptive])
    both = transient_and_effort(t, pose, ref, zeros, zeros, config, rate, steady, None, [adaptive, pid_kinematic])
    assert alone["dof"]["X"]["initial_error"] == 0.0                     # the ramp read as the setpoint itself
    assert both["dof"]["X"]["initial_error"] == pytest.approx(1e-4)      # the move, from where it started
