"""The rate observer (maglevd/controllers/rate_observer.py): kernel equality, its
rates against the simulator's truth beside the velocity filter's, the payload as
an acceleration bias, and the adaptive law's estimates with it."""
import numpy as np
import pytest

from maglevd.config.loader import defaults, load
from maglevd.controllers import adaptive
from maglevd.controllers.adaptive_law import EST_DB, N_EST
from maglevd.controllers.layout import COMMON_STATE
from maglevd.controllers.rate_observer import N_COV, discrete_model, observer_gains, observer_step, startup_gains
from tests.conftest import REPO, run_rows

S_VEL, S_OBS = COMMON_STATE.offset("vel"), COMMON_STATE.offset("obs")


def _design(config):
    o = config["controller"]["observer"]
    return (o["accel_per_pose"], o["accel_per_u"], o["pose_noise"], o["bandwidth_hz"], o["bias_hz"],
            1.0 / config["loop"]["rate_hz"])


def gains_for(config):
    return observer_gains(*_design(config))


def steady_from_the_start():
    """observer_step's start-up arguments for a filter on its steady-state gain throughout."""
    return np.zeros(3), np.zeros(N_COV), np.zeros(N_COV)


@pytest.mark.parametrize("load_std", [0.0, 5.0])
def test_compiled_and_plain_python_give_the_same_numbers(load_std):
    design = _design(defaults())
    ad, bd, gain = (a.ravel() for a in observer_gains(*design))
    noise, p0 = startup_gains(*design, load_std)
    out = []
    for fn in (observer_step, observer_step.py_func):
        rng = np.random.default_rng(3)
        est, rates, cov = np.zeros(15), np.zeros(5), np.zeros(N_COV)
        trace = []
        for k in range(200):
            pose, currents = rng.normal(size=5) * 1e-5, rng.normal(size=5) * 0.1
            fn(pose, currents, ad, bd, gain, np.array([1.0, 0, 0, 0, 0]), est, rates, k > 0, noise, p0, cov)
            trace.append(np.concatenate([est, rates, cov]))
        out.append(np.array(trace))
    assert np.array_equal(out[0], out[1])
    assert np.abs(out[0][:, 15:20]).max() > 0
    assert (out[0][-1, -1] != 0.0) == (load_std > 0)         # 200 samples in, the start-up still runs


def _run_filter(load_std, n, seed=5):
    """est and cov after each of n samples of the default design's filter on noisy
    poses and currents, Z starting uncertain by load_std on its bias."""
    design = _design(defaults())
    ad, bd, gain = (a.ravel() for a in observer_gains(*design))
    noise, p0 = startup_gains(*design, load_std)
    rng = np.random.default_rng(seed)
    est, rates, cov = np.zeros(15), np.zeros(5), np.zeros(N_COV)
    ests, covs = [], []
    for k in range(n):
        pose, currents = rng.normal(size=5) * 3e-7, rng.normal(size=5) * 0.05
        observer_step(pose, currents, ad, bd, gain, np.zeros(5), est, rates, k > 0, noise, p0, cov)
        ests.append(est.copy())
        covs.append(cov.copy())
    return np.array(ests), np.array(covs), (ad, gain, noise, p0)


def test_the_start_up_gain_is_the_kalman_filters_own_and_ends_on_the_steady_state_one():
    """With a start-up covariance on Z's bias, Z's covariance follows the Riccati
    recursion of the full 3x3 filter (NumPy, here), its gain falls to the steady-state
    one, and within START_TOLERANCE of it the start-up ends (the covariance zeroed);
    the other DOFs' estimates are those of a filter that never started uncertain."""
    n = 1200
    ests, covs, (ad, gain, noise, p0) = _run_filter(5.0, n)
    a = ad[18:27].reshape(3, 3)
    r, qa, qd = noise
    p = np.zeros((3, 3))
    p[np.triu_indices(3)] = p0
    p = p + np.triu(p, 1).T
    assert p[2, 2] == pytest.approx(25.0, rel=1e-3)
    gains = []
    for k in range(1, 400):
        pm = a @ p @ a.T + np.diag([0.0, qa, qd])
        kk = pm[:, 0] / (pm[0, 0] + r)
        p = pm - np.outer(kk, pm[0])
        gains.append(kk)
        assert covs[k] == pytest.approx(p[np.triu_indices(3)], rel=1e-9, abs=1e-30)
    assert gains[10][2] > 50 * gain[8]                       # at first the bias is learnt far faster
    ended = int(np.argmax(covs[:, 0] == 0.0))
    assert 300 < ended < n - 1 and np.all(covs[ended:] == 0.0) and np.all(covs[:ended, 0] > 0.0)
    assert np.all(np.abs(gains[-1] - gain[6:9]) < 0.02 * np.abs(gain[6:9]))   # 20 ms in: nearly steady
    steady, steady_covs, _ = _run_filter(0.0, n)
    assert np.all(steady_covs == 0.0)
    others = [i for i in range(15) if i // 3 != 2]
    assert np.array_equal(ests[:, others], steady[:, others])


def test_the_bias_takes_up_the_release_within_a_millisecond_when_the_filter_starts_uncertain():
    """From the Table II offsets with 250 g (the fast PID, configs/pid_fast.yaml, which
    sets initial_load_std), Z's bias holds over 30 % of its final value (the payload's)
    2 ms after the release; on the steady-state gain from the start under 10 %.  Not
    all of it: at +0.45 mm the linear model also misses part of the magnets' force,
    which the bias takes up until Z comes down."""
    from maglevd.campaign.run_one import simulate
    from maglevd.config.loader import apply_override, read_yaml
    with open(f"{REPO}/configs/pid_fast.yaml") as f:
        fast = read_yaml(f.read())["controller"]
    assert fast["observer"]["initial_load_std"] > 0
    share = {}
    for std in (fast["observer"]["initial_load_std"], 0.0):
        config = load(f"{REPO}/configs/table2.yaml", ["plant.payload_mass=0.25"])
        apply_override(config, "controller", fast, "pid_fast.yaml")
        config["controller"]["observer"]["initial_load_std"] = std
        rows, loop = simulate(config, 0.1)
        bias = rows[:, loop.layout.ctrl][:, loop.logged[0].offset + S_OBS + 3 * 2 + 2]
        final = bias[-200:].mean()
        assert final == pytest.approx(-0.25 / 0.675 * 9.81, rel=0.05)       # the payload's, on 0.675 kg
        share[std > 0] = bias[int(0.002 * config["loop"]["rate_hz"])] / final
    assert share[True] > 0.3 > 0.1 > share[False], share


def test_the_design_is_solved_once_per_arguments_and_each_caller_gets_its_own_arrays():
    from maglevd.controllers.rate_observer import _observer_design
    config = defaults()
    first = gains_for(config)
    hits = _observer_design.cache_info().hits
    again = gains_for(config)
    assert _observer_design.cache_info().hits == hits + 1
    for a, b in zip(first, again):
        assert np.array_equal(a, b) and a is not b
    first[2][:] = 0.0                             # a caller's copy, not the cached design
    assert np.array_equal(gains_for(config)[2], again[2])
    o = config["controller"]["observer"]
    other = observer_gains(o["accel_per_pose"], o["accel_per_u"], o["pose_noise"], [2 * f for f in o["bandwidth_hz"]],
                           o["bias_hz"], 1.0 / config["loop"]["rate_hz"])
    assert not np.array_equal(other[2], again[2])


def test_the_discrete_model_is_the_continuous_one_over_one_period():
    a, b, dt = -1000.0, 0.6, 5e-5
    ad, bd = discrete_model(a, b, dt)
    # y'' = a y from y = 1 at rest: y(dt) = cos(sqrt(-a) dt)
    assert ad[0, 0] == pytest.approx(np.cos(np.sqrt(-a) * dt), rel=1e-12)
    assert bd[1] == pytest.approx(b * np.sin(np.sqrt(-a) * dt) / np.sqrt(-a), rel=1e-9)
    # the bias enters as an acceleration: its effect on the rate over dt is about dt
    assert ad[1, 2] == pytest.approx(dt, rel=1e-6)


def test_the_filter_is_stable_and_its_poles_sit_near_the_bandwidth():
    config = defaults()
    ad, bd, gain = gains_for(config)
    for j in range(5):
        a = ad[j].reshape(3, 3)
        closed = a - np.outer(gain[j], [1.0, 0.0, 0.0]) @ a          # x+ = (I - L C) A x
        z = np.linalg.eigvals(closed)
        assert np.abs(z).max() < 1.0
        w = np.abs(np.log(z)) * config["loop"]["rate_hz"] / (2 * np.pi)   # Hz
        assert w.max() == pytest.approx(config["controller"]["observer"]["bandwidth_hz"][j], rel=0.6)


def _rate_error_rms(rates, payload=0.0, n=20000):
    config = load(f"{REPO}/configs/default.yaml", ["controller.type=pid", f"controller.rates={rates}",
                                                    f"plant.payload_mass={payload}"])
    rows, loop = run_rows(config, n)
    tail = rows[n // 2:]
    off = loop.logged[0].offset
    est = tail[:, loop.layout.ctrl][:, off + S_VEL:off + S_VEL + 5]
    true = tail[:, loop.layout.aux][:, 5:10]
    return np.sqrt(((est - true) ** 2).mean(axis=0)), rows, loop


def test_at_rest_its_rates_are_closer_to_the_truth_than_the_filtered_derivative():
    observer, _, _ = _rate_error_rms("observer")
    filtered, _, _ = _rate_error_rms("filter")
    assert np.all(observer < 0.5 * filtered), (observer, filtered)


def test_a_payload_is_taken_up_as_an_acceleration_bias():
    err_empty, _, _ = _rate_error_rms("observer")
    err_load, rows, loop = _rate_error_rms("observer", payload=0.25)
    assert np.all(err_load < 2.0 * err_empty + 1e-6)          # the rates stay right with 250 g
    off = loop.logged[0].offset
    bias_z = rows[-1, loop.layout.ctrl][off + S_OBS + 3 * 2 + 2]
    assert bias_z < -0.1                                      # m/s^2: the load pulls Z down


def _db_drift(rates, seconds=4):
    """Relative drift of the D_B estimates, once a second, at rest with 10x the sensor
    noise and 100x the adaptation gains of D_B and b (as the sigma-modification test)."""
    config = defaults()
    config["controller"]["type"] = "adaptive"
    config["controller"]["rates"] = rates
    config["plant"]["sensor_noise"] = 5e-6
    obs = config["controller"]["observer"]
    obs["pose_noise"] = [10 * v for v in obs["pose_noise"]]   # the observer told the noise it gets
    config["safety"]["enabled"] = False
    ad = config["controller"]["adaptive"]
    for name in ("b11", "b22", "DB_Z", "DB_phi", "DB_psi"):
        ad["gamma"][name] *= 100
    loop, drift = None, []
    for k in range(seconds):
        rows, loop = run_rows(config, 20000, first_seq=20000 * k, loop=loop)
        est = rows[-1, loop.layout.ctrl][adaptive.S_EST:adaptive.S_EST + N_EST]
        est0 = loop.ctrl[0][adaptive.GAINS.slice("initial")]
        drift.append(np.abs(est[EST_DB:EST_DB + 3] - est0[EST_DB:EST_DB + 3]) / est0[EST_DB:EST_DB + 3])
    return np.array(drift)


def test_the_adaptive_estimates_drift_less_on_the_observer_rates():
    """The observer's model is the fixed nominal one, so adapting the law's estimates
    does not change the rates they adapt on; with less noise in the sliding variables
    the gradient law's drift under noise (s zeta has a positive mean) is slower."""
    observer, filtered = _db_drift("observer"), _db_drift("filter")
    assert np.all(np.isfinite(observer))
    assert np.all(observer[-1] < filtered[-1]), (observer[-1], filtered[-1])


@pytest.mark.parametrize("compiled", [True, False])
def test_with_mass_from_load_x_is_predicted_on_the_mass_the_z_bias_implies(compiled):
    """A Z bias d is a payload of -d/g times the nominal mass (load_mass_ratio, clamped
    to 0.5..2): X's input then accelerates the carrier 1/ratio as much, and the
    other DOFs' predictions do not change; without the flag X's does not either."""
    from maglevd.controllers.rate_observer import load_mass_ratio
    step_fn = observer_step if compiled else observer_step.py_func
    ratio_fn = load_mass_ratio if compiled else load_mass_ratio.py_func
    for bias, expected in ((0.0, 1.0), (-0.37 * 9.81, 1.37), (20.0, 0.5), (-30.0, 2.0)):
        est = np.zeros(15)
        est[3 * 2 + 2] = bias
        assert ratio_fn(est) == pytest.approx(expected)
    ad, bd, _ = (a.ravel() for a in gains_for(defaults()))
    no_gain = np.zeros(15)                          # the prediction alone
    currents = np.array([0.3, -0.2, 0.1, 0.05, -0.05])
    out = {}
    for flag in (0.0, 1.0):
        for bias in (0.0, -0.37 * 9.81):
            est, rates = np.zeros(15), np.zeros(5)
            est[3 * 2 + 2] = bias
            step_fn(np.zeros(5), currents, ad, bd, no_gain, np.array([flag, 0, 0, 0, 0]), est, rates, True,
                    *steady_from_the_start())
            out[flag, bias] = est.copy()
    loaded = -0.37 * 9.81
    assert out[1.0, 0.0][1] == out[0.0, 0.0][1] != 0.0                   # no load: the nominal model
    assert out[1.0, loaded][1] == pytest.approx(out[0.0, loaded][1] / 1.37, rel=1e-12)
    assert np.array_equal(out[1.0, loaded][3:], out[0.0, loaded][3:])      # theta .. psi as before


def test_the_pid_scales_its_x_command_by_the_same_ratio():
    """stages.mass_scale, which the kinematic PID runs after its loops: u_X x ratio
    where observer.mass_from_load is on (the default), nothing else touched; off,
    or without the observer, the command as the loops gave it."""
    from maglevd.config.loader import load
    from maglevd.controllers import pid_kinematic
    from maglevd.controllers.registry import make_arrays
    from maglevd.controllers.stages import G_OBS_MASS, S_OBS, S_U, mass_scale
    for fn in (mass_scale, mass_scale.py_func):
        for overrides, scaled in (([], True), (["controller.observer.mass_from_load=false"], False),
                                  (["controller.rates=filter"], False)):
            gains, state = make_arrays(load(f"{REPO}/configs/table2.yaml", ["controller.type=pid"] + overrides),
                                       pid_kinematic)
            assert list(gains[G_OBS_MASS:G_OBS_MASS + 5]) == [1.0 if scaled else 0.0, 0, 0, 0, 0]
            u = np.array([0.2, -0.1, 1.5, 0.3, -0.4])
            state[S_U:S_U + 5] = u
            state[S_OBS + 3 * 2 + 2] = -0.37 * 9.81
            fn(gains, state)
            assert state[S_U] == pytest.approx(u[0] * (1.37 if scaled else 1.0), rel=1e-12)
            assert np.array_equal(state[S_U + 1:S_U + 5], u[1:])


def test_a_payload_no_longer_makes_the_fast_pids_x_overshoot():
    """From the Table II offsets with 250 g the fast PID (configs/pid_fast.yaml)
    overshot X by 6 um on the nominal model, 0.6 um empty; on the mass the Z bias
    implies, under 2 um (true pose)."""
    from maglevd.campaign.run_one import simulate
    from maglevd.config.loader import apply_override, read_yaml
    with open(f"{REPO}/configs/pid_fast.yaml") as f:
        fast = read_yaml(f.read())["controller"]
    overshoot = {}
    for on in (False, True):
        config = load(f"{REPO}/configs/table2.yaml", ["plant.payload_mass=0.25"])
        apply_override(config, "controller", fast, "pid_fast.yaml")
        config["controller"]["observer"]["mass_from_load"] = on
        rows, loop = simulate(config, 0.06)
        overshoot[on] = -rows[:, loop.layout.aux][:, 0].min()          # X starts at +0.55 mm
    assert overshoot[False] > 4e-6 and overshoot[True] < 2e-6, overshoot


@pytest.mark.parametrize("compiled", [True, False])
def test_a_bumpless_switch_into_the_pid_continues_the_old_command_through_the_mass_scaling(compiled):
    """pid_kinematic.continue_command: the integrators take the difference between the
    old controller's command and the PID's, X's divided by the mass ratio, so that
    the next sample's command -- X's multiplied by the ratio again (mass_scale) --
    continues the old one instead of jumping by (ratio - 1) x that difference."""
    from maglevd.controllers import pid_kinematic as pk
    from maglevd.controllers.registry import make_arrays
    cont = pk.continue_command if compiled else pk.continue_command.py_func
    gains, state = make_arrays(load(f"{REPO}/configs/table2.yaml", ["controller.type=pid"]), pk)
    state[S_OBS + 3 * 2 + 2] = -0.37 * 9.81                        # a payload: ratio 1.37
    u_new = np.array([0.2, -0.1, 1.5, 0.3, -0.4])                  # the PID's own command, X scaled
    state[pk.S_U:pk.S_U + 5] = u_new
    old = np.zeros_like(state)
    u_old = np.array([0.5, 0.1, 1.0, 0.2, -0.1])
    old[pk.S_U:pk.S_U + 5] = u_old
    before = state[pk.S_INTEGRATOR:pk.S_INTEGRATOR + 5].copy()
    cont(old, np.zeros(5), gains, state, np.zeros(5))
    grown = state[pk.S_INTEGRATOR:pk.S_INTEGRATOR + 5] - before
    assert np.allclose(state[pk.S_U:pk.S_U + 5], u_old)
    assert grown[0] == pytest.approx((u_old[0] - u_new[0]) / 1.37, rel=1e-12)
    assert np.allclose(grown[1:], (u_old - u_new)[1:], rtol=1e-12)
    # the next sample: X's unscaled command plus the integrator's growth, scaled again, is the old one
    assert (u_new[0] / 1.37 + grown[0]) * 1.37 == pytest.approx(u_old[0], rel=1e-12)
