"""Controllers (paper 000 adaptive, paper 001 PID) on the nonlinear plant and on the
linear model they were designed on."""
import os
import subprocess
import sys

import numpy as np
import pytest

from maglevd.config.loader import ConfigError, defaults, load
from maglevd.controllers import adaptive
from maglevd.controllers.adaptive_law import (
    EST_DA,
    EST_DB,
    EST_DC,
    EST_V,
    N_EST,
    adaptive_law,
)
from maglevd.controllers.current_loop import current_loops
from maglevd.controllers.registry import make_arrays
from maglevd.rt.kinematics import currents_from_modal, modal_from_currents
from tests.conftest import REPO, run_rows

TABLE2 = os.path.join(REPO, "configs", "table2.yaml")


@pytest.mark.parametrize("payload", [0.0, 0.25])
@pytest.mark.parametrize("kind,partition", [("adaptive", "kinematic"), ("pid", "kinematic"), ("pid", "naive")])
def test_every_controller_settles_from_the_table2_offsets(kind, partition, payload):
    # the controller alone: with the safety monitor on, the naive partition with the
    # payload rightly trips sensor_range in its transient (tests/test_faults.py)
    config = load(TABLE2, [f"controller.type={kind}", f"controller.partition={partition}",
                           f"plant.payload_mass={payload}", "safety.enabled=false"])
    rows, loop = run_rows(config, 16000)            # 0.8 s
    assert np.all(np.isfinite(rows))
    truth = rows[:, loop.layout.aux][:, :5]
    stop = config["plant"]["stop_lateral"]
    assert np.abs(truth[:, [0, 2]]).max() < stop      # never reached a stop
    tail = truth[-4000:]                              # the last 0.2 s
    assert np.abs(tail[:, [0, 2]]).max() < 20e-6      # within 20 um of the operating point
    assert np.abs(tail[:, [1, 3, 4]]).max() < 2e-4    # within 0.2 mrad


def test_input_transforms_invert():
    rng = np.random.default_rng(0)
    u, back, i = np.zeros(5), np.zeros(5), np.zeros(5)
    for _ in range(50):
        currents = rng.normal(size=5)
        modal_from_currents(currents, u)
        currents_from_modal(u, i)
        np.testing.assert_allclose(i, currents, rtol=1e-12, atol=1e-15)
        u0 = rng.normal(size=5)
        currents_from_modal(u0, i)
        modal_from_currents(i, back)
        np.testing.assert_allclose(back, u0, rtol=1e-12, atol=1e-15)


# ---- the linear model of paper 000 eq. 3.3-3.8, noise free ---------------------------

TRUE = {"b": np.array([0.0426, 0.00668, 1.67, 0.0798, 0.17]),      # b11, b22, D_B
        "a": np.array([45.9, 2.75, -1802.0, -92.1, -104.5]),      # a11, a22, a33, a44, a55
        "v": np.array([0.02, -0.003, 0.3, 0.01, -0.02]),
        "dc": np.array([0.5, -0.3, -234.0, 3.0, 2.0, -1.0, 5.0, -4.0, 1.0, 0.5, 0.2, -0.4])}


def _linear_model_accel(pose, u):
    """Paper 000 eq. 3.3-3.7 (with eq. 3.8's D_C H)."""
    b, a, v, dc = TRUE["b"], TRUE["a"], TRUE["v"], TRUE["dc"]
    X, th, Z, ph, ps = pose
    h = np.array([X, th, u[0] * Z, u[1] * Z, u[0] * ph, u[1] * ph, u[0] * ps, u[1] * ps])
    dch = np.array([dc[0] * h[4] + dc[1] * h[5], dc[2:10] @ h, dc[10] * h[4] + dc[11] * h[5]])
    acc = np.zeros(5)
    acc[:2] = (a[:2] * pose[:2] + u[:2] + v[:2]) / b[:2]
    acc[2:] = (a[2:] * pose[2:] + u[2:] + dch + v[2:]) / b[2:]
    return acc


def _lyapunov(pose, vel, est, law, gamma):
    """V1 + V1' (eq. 3.19 for X and theta) + V2 (eq. 3.22)."""
    b, a, v, dc = TRUE["b"], TRUE["a"], TRUE["v"], TRUE["dc"]
    lam = law[0:2]
    lam1 = law[8:11]
    V = 0.0
    for d in range(2):
        s = vel[d] + lam[d] * pose[d]
        k = 3 * d
        V += 0.5 * (b[d] * s * s + (a[d] - est[k]) ** 2 / gamma[k] + (b[d] - est[k + 1]) ** 2 / gamma[k + 1]
                    + (v[d] - est[k + 2]) ** 2 / gamma[k + 2])
    S = vel[2:] + lam1 * pose[2:]
    V += 0.5 * np.sum(b[2:] * S * S)
    V += 0.5 * np.sum((-a[2:] - est[EST_DA:EST_DA + 3]) ** 2 / gamma[EST_DA:EST_DA + 3])
    V += 0.5 * np.sum((b[2:] - est[EST_DB:EST_DB + 3]) ** 2 / gamma[EST_DB:EST_DB + 3])
    V += 0.5 * np.sum((v[2:] - est[EST_V:EST_V + 3]) ** 2 / gamma[EST_V:EST_V + 3])
    V += 0.5 * np.sum((dc - est[EST_DC:EST_DC + 12]) ** 2 / gamma[EST_DC:EST_DC + 12])
    return V


def test_adaptive_laws_make_the_lyapunov_function_non_increasing():
    config = defaults()
    ad = config["controller"]["adaptive"]
    ad["projection"], ad["sigma"] = 0.0, 0.0                # the paper's exact laws
    for name in ad["gamma"]:
        ad["gamma"][name] = max(ad["gamma"][name], 1.0)     # every estimate adapts
    gains, _ = make_arrays(dict(config, controller=dict(config["controller"], type="adaptive")), adaptive)
    law = gains[adaptive.GAINS.slice("law")].copy()
    gamma = gains[adaptive.GAINS.slice("gamma")].copy()
    est0 = gains[adaptive.GAINS.slice("initial")].copy()
    est = est0.copy()
    est[[0, 1, 3, 4]] *= (0.7, 1.3, 1.2, 0.8)                # start from wrong estimates
    est[EST_DB:EST_DB + 3] *= 1.25
    est_start = est.copy()
    pose = np.array([3e-4, 2e-3, 2e-4, 1e-3, -1e-3])
    vel = np.zeros(5)
    s, u = np.zeros(5), np.zeros(5)
    dt = 1e-6
    values = []
    for k in range(60000):                                  # 60 ms, semi-implicit Euler
        if k % 100 == 0:
            values.append(_lyapunov(pose, vel, est, law, gamma))
        adaptive_law(pose, vel, np.zeros(5), law, gamma, est0, est, dt, s, u, (0.0,) * 5, 1.0, 1.0)
        vel = vel + dt * _linear_model_accel(pose, u)
        pose = pose + dt * vel
    values = np.array(values)
    # V' = -b lam s^2 - S^T D_B Lam2 S <= 0 (eq. 3.21, 3.24): never rises (beyond
    # the Euler step's rounding), and falls by what the errors' energy was
    assert np.all(np.diff(values) <= 1e-9 * values[0]), np.diff(values).max() / values[0]
    s_energy0 = values[0] - _lyapunov(np.zeros(5), np.zeros(5), est_start, law, gamma)
    assert values[0] - values[-1] > 0.5 * s_energy0 > 0
    assert np.abs(pose).max() < 1e-5


@pytest.mark.parametrize("compiled", [True, False])
def test_a_dof_the_coils_could_not_deliver_does_not_adapt_further_that_way(compiled):
    """hold_when_saturated: Z's last command was more negative than the coils
    delivered (excess < 0) and its sliding variable s > 0, so adapting would push
    u further down (every update moves u by -s x a square): Z's estimates stay
    put, the other DOFs' adapt, and Z's command is still computed.  With the
    excess the other way (adapting brings the command back), or the option off,
    Z adapts."""
    from maglevd.controllers.adaptive_law import EST_DA, EST_V, LAW_HOLD_SATURATED
    law_fn = adaptive_law if compiled else adaptive_law.py_func
    config = defaults()
    config["controller"]["type"] = "adaptive"
    gains, _ = make_arrays(config, adaptive)
    law = gains[adaptive.GAINS.slice("law")].copy()
    assert law[LAW_HOLD_SATURATED] == 1.0                       # on by default
    gamma, est0 = gains[adaptive.GAINS.slice("gamma")].copy(), gains[adaptive.GAINS.slice("initial")].copy()
    pose, vel = np.array([1e-4, 1e-3, 2e-4, 1e-3, -1e-3]), np.array([0.0, 0.0, -0.01, 0.0, 0.02])
    z_estimates = [EST_DA, EST_DB, EST_V]                        # D_A, D_B, v of Z
    for hold, excess_z, z_moves in ((1.0, -1.0, False), (1.0, 1.0, True), (0.0, -1.0, True)):
        law[LAW_HOLD_SATURATED] = hold
        est, s, u = est0.copy(), np.zeros(5), np.zeros(5)
        for _ in range(100):
            law_fn(pose, vel, np.zeros(5), law, gamma, est0, est, 1e-4, s, u, (0.0, 0.0, excess_z, 0.0, 0.0),
                   1.0, 1.0)
        assert s[2] > 0.0
        assert np.any(est[z_estimates] != est0[z_estimates]) == z_moves, (hold, excess_z)
        assert est[EST_V + 2] != est0[EST_V + 2] and est[2] != est0[2]   # psi's v and X's v adapt
        assert u[2] != 0.0


@pytest.mark.parametrize("compiled", [True, False])
def test_the_adaptive_laws_x_mass_follows_the_load_the_observer_learnt(compiled):
    """mass_from_load: an acceleration bias d on Z is a payload of -d/g times the
    nominal mass, so X's b_hat zeta term is scaled by 1 - d/g (clamped to 0.5..2);
    off, or without the observer, by 1."""
    from maglevd.controllers.adaptive_law import LAW_LAM
    ratio = adaptive.mass_ratio if compiled else adaptive.mass_ratio.py_func
    law_fn = adaptive_law if compiled else adaptive_law.py_func
    config = defaults()
    config["controller"]["type"] = "adaptive"
    gains, state = make_arrays(config, adaptive)
    assert gains[adaptive.G_MASS_FROM_LOAD] == 1.0
    for bias, expected in ((0.0, 1.0), (-0.3 * 9.81, 1.3), (20.0, 0.5), (-30.0, 2.0)):
        state[adaptive.S_BIAS_Z] = bias
        assert ratio(gains, state) == pytest.approx(expected)
    for off in (["controller.adaptive.mass_from_load=false"], ["controller.rates=filter"]):
        g_off, s_off = make_arrays(load(TABLE2, ["controller.type=adaptive"] + off), adaptive)
        s_off[adaptive.S_BIAS_Z] = -3.0
        assert ratio(g_off, s_off) == 1.0
    # the law: u1 = -(b_hat r zeta + a_hat X + v_hat), so r = 2 moves u1 by -b_hat zeta
    law = gains[adaptive.GAINS.slice("law")].copy()
    gamma, est0 = gains[adaptive.GAINS.slice("gamma")].copy(), gains[adaptive.GAINS.slice("initial")].copy()
    pose, vel = np.array([1e-4, 1e-3, 2e-4, 1e-3, -1e-3]), np.array([0.01, 0.0, -0.01, 0.0, 0.02])
    u = {}
    for r in (1.0, 2.0):
        est, s, u[r] = est0.copy(), np.zeros(5), np.zeros(5)
        law_fn(pose, vel, np.zeros(5), law, gamma, est0, est, 1e-4, s, u[r], (0.0,) * 5, r, 1.0)
    lam = law[LAW_LAM]
    assert u[2.0][0] - u[1.0][0] == pytest.approx(-est0[1] * (lam * lam * pose[0] + 2 * lam * vel[0]))
    assert np.array_equal(u[2.0][1:], u[1.0][1:])                 # theta and the vertical DOFs unchanged


@pytest.mark.parametrize("compiled", [True, False])
def test_the_load_estimate_starts_fast_and_relaxes_to_its_gain(compiled):
    """controller.adaptive.load_gain_start: gamma v3's multiple is the start at the
    controller's first sample, 1 + (start - 1) / e after load_gain_tau_s, and 1 when the
    start is 1 (off); the law's Z load estimate moves that much faster (the age is
    the common state's run_s, counted by stages.begin)."""
    from maglevd.controllers.adaptive_law import EST_V
    scale = adaptive.load_gain_scale if compiled else adaptive.load_gain_scale.py_func
    law_fn = adaptive_law if compiled else adaptive_law.py_func
    config = defaults()
    gains, state = make_arrays(config, adaptive)
    a = config["controller"]["adaptive"]
    start, tau = a["load_gain_start"], a["load_gain_tau_s"]
    assert start > 1.0
    assert scale(gains, state) == pytest.approx(start)
    state[adaptive.S_RUN_S] = tau
    assert scale(gains, state) == pytest.approx(1.0 + (start - 1.0) / np.e)
    gains[adaptive.G_LOAD_GAIN] = 1.0
    assert scale(gains, state) == 1.0
    law = gains[adaptive.GAINS.slice("law")]
    gamma, est0 = gains[adaptive.GAINS.slice("gamma")].copy(), gains[adaptive.GAINS.slice("initial")].copy()
    pose, vel = np.array([0.0, 0.0, 2e-4, 0.0, 0.0]), np.array([0.0, 0.0, -0.01, 0.0, 0.0])
    moved = []
    for multiple in (1.0, 3.0):
        est, s, u = est0.copy(), np.zeros(5), np.zeros(5)
        law_fn(pose, vel, np.zeros(5), law, gamma, est0, est, 1e-4, s, u, (0.0,) * 5, 1.0, multiple)
        moved.append(est[EST_V] - est0[EST_V])
        assert np.array_equal(est[EST_V + 1:EST_V + 3], est0[EST_V + 1:EST_V + 3])
    assert moved[0] != 0.0 and moved[1] == pytest.approx(3.0 * moved[0])


@pytest.mark.parametrize("sigma", [0.0, 2.0])
def test_estimates_drift_under_noise_unless_sigma_modification_bounds_them(sigma):
    config = defaults()
    config["controller"]["type"] = "adaptive"
    config["plant"]["sensor_noise"] = 5e-6                  # ten times the nominal noise
    config["safety"]["enabled"] = False                     # the estimator alone
    ad = config["controller"]["adaptive"]
    ad["projection"], ad["sigma"] = 0.0, sigma
    for name in ("b11", "b22", "DB_Z", "DB_phi", "DB_psi"):
        ad["gamma"][name] *= 100                            # fast enough to see drift in 10 s
    loop, drift = None, []
    est_slice = slice(adaptive.S_EST, adaptive.S_EST + N_EST)
    for k in range(10):
        rows, loop = run_rows(config, 20000, first_seq=20000 * k, loop=loop)
        est = rows[-1, loop.layout.ctrl][est_slice]
        est0 = loop.ctrl[0][adaptive.GAINS.slice("initial")]
        drift.append(np.abs(est[EST_DB:EST_DB + 3] - est0[EST_DB:EST_DB + 3]) / est0[EST_DB:EST_DB + 3])
    drift = np.array(drift)
    assert np.all(np.isfinite(drift))
    if sigma == 0.0:        # the pure gradient law keeps drifting (s zeta has a positive mean under noise)
        assert np.all(drift[9] > 1.6 * drift[4])
    else:                   # bounded: no growth over the second half
        assert np.all(drift[9] < 1.15 * drift[4] + 1e-3)
        assert np.all(drift < 5.0)


def test_current_loop_tracks_a_step_without_windup_at_the_clamp():
    config = defaults()
    config["controller"]["type"] = "pid"
    from maglevd.controllers import pid_kinematic
    gains, _ = make_arrays(config, pid_kinematic)
    from maglevd.controllers.layout import COMMON_GAINS as G
    kp, ki, ff = gains[G.slice("cur_kp")], gains[G.slice("cur_ki")], gains[G.slice("cur_ff")]
    clamp, dt = gains[G.offset("v_clamp")], gains[G.offset("dt")]
    r = np.array(config["controller"]["current_loop"]["coil_resistance"])
    ind = np.array(config["controller"]["current_loop"]["coil_inductance"])
    k_a = config["controller"]["current_loop"]["amplifier_gain"]
    i = np.zeros(5)
    integ, volts = np.zeros(5), np.zeros(5)

    def run(i_cmd, n):
        nonlocal i
        hist = []
        for _ in range(n):
            current_loops(i_cmd, i, kp, ki, ff, clamp, dt, integ, 0, volts)
            for _ in range(10):                         # the coil, finer than the loop
                i = i + dt / 10 * (k_a * volts - r * i) / ind
            hist.append(i.copy())
        return np.array(hist), volts.copy()

    target = np.array([0.5, -0.5, 2.0, 4.0, -4.0])        # large enough to saturate the output at first
    hist, _ = run(target, 2000)                          # 0.1 s
    assert np.any(np.abs(volts) <= clamp)
    overshoot = np.max((hist - target) * np.sign(target), axis=0)
    assert np.all(overshoot < 0.02 * np.abs(target))
    np.testing.assert_allclose(hist[-1], target, rtol=1e-3)
    # ask for more than the clamp can give for a while, then come back: no windup
    run(np.array([5.0, 5.0, 10.0, 10.0, 10.0]), 2000)
    assert np.all(np.abs(integ) <= clamp)
    hist, _ = run(np.array([0.2, 0.2, 0.5, 0.5, 0.5]), 400)   # 20 ms
    np.testing.assert_allclose(hist[-1], [0.2, 0.2, 0.5, 0.5, 0.5], rtol=0.02)


@pytest.mark.parametrize("override,key", [
    ("controller.pid.kinematic.kp=[-1, 2, 3, 4, 5]", "controller.pid.kinematic.kp[0]"),
    ("controller.pid.kinematic.kd=[1, 2, 3]", "controller.pid.kinematic.kd"),
    ("controller.adaptive.lambda_x=.nan", "controller.adaptive.lambda_x"),
    ("controller.adaptive.gamma.v3=-5", "controller.adaptive.gamma.v3"),
    ("controller.adaptive.gamma.v9=1", "controller.adaptive.gamma.v9"),
    ("controller.pid.kinematic.kq=[1, 2, 3, 4, 5]", "controller.pid.kinematic.kq"),
    ("controller.adaptive.gp=hello", "controller.adaptive.gp"),
])
def test_bad_gains_are_refused_naming_the_key(override, key):
    with pytest.raises(ConfigError) as err:
        load(TABLE2, [override])
    assert key in str(err.value)


def test_kernels_give_the_same_numbers_compiled_and_as_plain_python(tmp_path):
    script = os.path.join(REPO, "tests", "controller_trace.py")
    env = dict(os.environ, PYTHONPATH=REPO)
    for name, flag in (("jit", "0"), ("py", "1")):
        subprocess.run([sys.executable, script, str(tmp_path / f"{name}.npz")], check=True, cwd=REPO,
                       env=dict(env, NUMBA_DISABLE_JIT=flag), timeout=300)
    jit, py = np.load(tmp_path / "jit.npz"), np.load(tmp_path / "py.npz")
    for name in jit.files:
        assert np.array_equal(jit[name], py[name]), name
        assert np.abs(jit[name][:, :5]).max() > 0          # they did command something


def test_the_naive_pairing_is_nearly_decoupled_and_the_others_are_not():
    """README, "The naive partition": the RGA of our naive sensor-coil pairing stays
    near 1 from DC to 50 Hz; swapping the lateral sensors makes those loops fight."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("rga", os.path.join(REPO, "scripts", "naive_partition_rga.py"))
    rga = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rga)
    from maglevd.config.loader import load
    from maglevd.controllers.pid_naive import PAIRING
    g = rga.current_to_sensor(load(os.path.join(REPO, "configs", "default.yaml")))
    for f in (0.0, 50.0):
        assert all(0.6 < v < 1.4 for v in rga.paired_rga(g, PAIRING, f)), f
    swapped = (PAIRING[2],) + tuple(PAIRING[1:2]) + (PAIRING[0],) + tuple(PAIRING[3:])
    assert all(abs(v) < 0.3 for v in rga.paired_rga(g, swapped, 0.0)[0::2][:2])


def test_integral_separation_keeps_theta_under_the_papers_overshoot():
    """From the Table II offsets (5.8 mrad in theta), integrating only inside
    controller.pid.kinematic.integration_band keeps the integrator from winding up
    during the approach: theta's overshoot drops under paper 000's 0.33 mrad."""
    from maglevd.campaign.run_one import metrics_row
    out = {}
    for name, band in (("separated", None), ("always", "[0,0,0,0,0]")):
        over = ["controller.type=pid"] + ([f"controller.pid.kinematic.integration_band={band}"] if band else [])
        config = load(TABLE2, over)
        rows, loop = run_rows(config, 16000)
        out[name] = metrics_row(rows, loop, config)
    assert out["separated"]["overshoot.theta"] < 3.3e-4 < out["always"]["overshoot.theta"]
    assert out["separated"]["settling_2pct_s.theta"] <= out["always"]["settling_2pct_s.theta"]
    assert out["separated"]["fault"] == "none"


def test_a_live_switch_into_the_adaptive_law_inherits_the_running_controllers_age():
    """bank.step copies the common state, run_s with it, on a bumpless switch: the
    adaptive law switched in on a levitating stage does not start its load estimate
    fast (a release is the controller's first sample, or a reset's fresh state)."""
    from maglevd.controllers import bank, pid_kinematic
    from maglevd.controllers.stages import S_RUN_S
    from maglevd.controllers.table import CONTROLLERS
    index = {c.module_name: i for i, c in enumerate(CONTROLLERS)}
    pid, ada = index[pid_kinematic.__name__], index[adaptive.__name__]
    config = defaults()
    gains, state = bank.make_bank_arrays(config, active=pid)
    dt = 1.0 / config["loop"]["rate_hz"]
    pose, currents, volts = np.zeros(5), np.zeros(5), np.zeros(5)
    for k in range(2000):                                            # 0.1 s under the PID
        bank.step(k * dt, pose, currents, gains, state, volts)
    gains[bank.PENDING], gains[bank.ACTIVE] = pid + 1.0, ada
    bank.step(2000 * dt, pose, currents, gains, state, volts)
    ada_state = state[bank.state_slice(ada)]
    assert ada_state[S_RUN_S] == pytest.approx(2001 * dt)
    a = config["controller"]["adaptive"]
    assert adaptive.load_gain_scale(gains[bank.gains_slice(ada)], ada_state) == \
        pytest.approx(1.0 + (a["load_gain_start"] - 1.0) * np.exp(-2001 * dt / a["load_gain_tau_s"]))
