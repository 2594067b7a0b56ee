"""The reference's moves (maglevd/controllers/reference.py): a ramp that cruises at
its rate and, with a deceleration, arrives at rest; its rate along the move;
coordinated DOFs that arrive together; a change of the offsets mid-move; the PID's
integrator held while a DOF's reference moves, and its D term fed the ramp's rate."""
import numpy as np
import pytest

from maglevd.controllers.reference import M_GOAL, N_MOVE, move_rate, profile, profile_speed, reference

DT = 5e-5
RATE = np.array([0.0, 0.0, 0.025, 0.15, 0.15])
NO_EXC = np.array([-1.0, 0, 0, 1, 1, 0, 1])


def _run(ref0, pose0, n, decel, sync, compiled=True, change=None, accel=(0.0,) * 5, exc=NO_EXC, rates=None):
    """The reference over n samples from a carrier at pose0; change: (sample, new ref0);
    rates: an [n, 5] array for its rate each sample."""
    fn, rate_fn = (reference, move_rate) if compiled else (reference.py_func, move_rate.py_func)
    ref, move, out = np.zeros(5), np.zeros(N_MOVE), np.zeros((n, 5))
    ref0, accel = np.array(ref0, dtype=float), np.array(accel, dtype=float)
    for k in range(n):
        if change is not None and k == change[0]:
            ref0 = np.array(change[1], dtype=float)
        fn(k * DT, ref0, exc, ref, RATE, sync, accel, decel, DT, k > 0, np.array(pose0, dtype=float), move)
        out[k] = ref
        if rates is not None:
            rates[k] = [rate_fn(move, RATE, sync, accel, decel, i) for i in range(5)]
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
    mid = 0.5 * (tau[1:] + tau[:-1])                                      # the speed is the slope
    assert np.allclose([profile_speed(x, accel, decel) for x in mid], speed, atol=2e-3 * cruise)
    assert profile_speed(1.0, accel, decel) == profile_speed(-0.1, accel, decel) == 0.0


@pytest.mark.parametrize("accel, sync", [((0.0,) * 5, False), ((0.0, 0.0, 0.3, 0.1, 0.0), False),
                                         ((0.0, 0.0, 0.3, 0.1, 0.0), True)])
def test_the_rate_is_the_references_own_slope_and_zero_off_a_move(accel, sync):
    """The rate the kinematic PID feeds its D term (move_rate): the slope of the
    reference along the move, 0 on a DOF that steps, once the move has arrived, and
    under an excitation, where the move does not advance."""
    pose0 = [5e-4, 5e-3, 4.5e-4, 3.5e-3, 3.35e-3]
    vel = np.zeros((1200, 5))
    out, _ = _run([0.0] * 5, pose0, 1200, 0.4, sync, accel=accel, rates=vel)
    slope = np.diff(out, axis=0) / DT
    assert np.allclose(vel[1:], slope, rtol=0.0, atol=0.02 * RATE.max())   # within 2 % of the fastest rate
    assert np.all(vel[:, :2] == 0.0)                                        # X, theta step
    arrived = np.nonzero(out[:, 2] == 0.0)[0][0]
    assert np.all(vel[arrived:, 2] == 0.0) and vel[arrived // 2, 2] < -0.5 * RATE[2]      # mid-move: under way
    plain = np.zeros((1200, 5))
    _run([0.0] * 5, pose0, 1200, 0.4, sync, accel=accel, compiled=False, rates=plain)
    assert np.array_equal(vel, plain)
    chirp = np.array([3.0, 1, 1e-5, 10.0, 100.0, 0.0, 1.0])               # a chirp on phi from the start
    excited = np.zeros((1200, 5))
    _run([0.0] * 5, pose0, 1200, 0.4, sync, accel=accel, exc=chirp, rates=excited)
    assert np.all(excited == 0.0)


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


def test_the_pids_z_follows_its_ramp_when_its_d_term_takes_the_ramps_rate():
    """From the Table II offsets, the kinematic PID's Z (rate_feedforward on by
    default) stays within a few um of its ramp; with the D term on the measured rate
    alone the carrier lags the same ramp by tens of um, and overshoots its end."""
    from maglevd.config.loader import load
    from maglevd.controllers.layout import COMMON_STATE
    from tests.conftest import REPO, run_rows
    lag, over = {}, {}
    for ff in ("[0, 0, 1, 0, 0]", "[0, 0, 0, 0, 0]"):
        config = load(f"{REPO}/configs/table2.yaml", ["controller.type=pid", "plant.sensor_noise=0.0",
                                                       f"controller.pid.kinematic.rate_feedforward={ff}"])
        rows, loop = run_rows(config, 2000)
        ref_z = rows[:, loop.layout.ctrl][:, COMMON_STATE.offset("ref") + 2]
        z = rows[:, loop.layout.aux][:, 2]                                  # the true pose
        moving = ref_z != 0.0
        lag[ff], over[ff] = np.max(np.abs(z - ref_z)[moving]), -z.min()
    fed, alone = lag["[0, 0, 1, 0, 0]"], lag["[0, 0, 0, 0, 0]"]
    assert fed < 0.3 * alone and fed < 2e-5, (fed, alone)
    assert over["[0, 0, 1, 0, 0]"] < 0.3 * over["[0, 0, 0, 0, 0]"], over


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
    at 0.03 m/s, Z at 0.017 m/s and psi at 0.12 rad/s, the adaptive law Z at 0.016 m/s and
    psi at 0.18 rad/s, the others the common rates; a number set in the config is every
    controller's.  reference_acceleration too: the kinematic PID's Z ramp starts from rest."""
    from maglevd.config.loader import apply_override, defaults
    from maglevd.controllers import adaptive, bank, pid_kinematic, pid_naive
    from maglevd.controllers.layout import COMMON_GAINS
    from maglevd.controllers.registry import reference_accelerations, reference_rates
    from maglevd.controllers.table import CONTROLLERS
    config = defaults()
    assert reference_rates(config, pid_kinematic) == [0.03, 0.0, 0.017, 0.15, 0.12]
    assert reference_accelerations(config, pid_kinematic) == [0.0, 0.0, 0.2, 0.0, 0.0]
    assert reference_accelerations(config, adaptive) == reference_accelerations(config, pid_naive) == [0.0] * 5
    assert reference_rates(config, adaptive) == [0.0, 0.0, 0.016, 0.15, 0.18]
    assert reference_rates(config, pid_naive) == [0.0, 0.0, 0.0225, 0.15, 0.15]
    gains, _ = bank.make_bank_arrays(config)
    for module in (pid_kinematic, adaptive):
        k = next(i for i, c in enumerate(CONTROLLERS) if c.module_name == module.__name__)
        slot = gains[bank.G_BOUNDS[k]:bank.G_BOUNDS[k + 1]]
        assert list(slot[COMMON_GAINS.slice("ref_rate")]) == reference_rates(config, module)
        assert list(slot[COMMON_GAINS.slice("ref_accel")]) == reference_accelerations(config, module)
    apply_override(config, "controller.reference_rate.X", 0.08, "test")
    apply_override(config, "controller.reference_rate.psi", 0.0, "test")
    assert reference_rates(config, pid_kinematic)[0] == reference_rates(config, adaptive)[0] == 0.08
    assert reference_rates(config, adaptive)[4] == 0.0
    apply_override(config, "controller.reference_acceleration.Z", 0.0, "test")
    assert reference_accelerations(config, pid_kinematic)[2] == 0.0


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
