"""The linear-model design analysis (maglevd/design/modal_loop.py, python-control)
against what is known independently: the continuous-time loop, the nonlinear sim."""
import math

import numpy as np
import pytest

from maglevd.config.loader import defaults, load
from maglevd.design.modal_loop import filter_rates, pid_design_figures
from tests.conftest import REPO

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def test_the_round_one_pid_matches_its_continuous_time_loop():
    """With the velocity filter: the -3 dB bandwidth of the discrete model is the
    continuous loop's (kp + ki/s) G / (1 + (kp + ki/s + kd s F) G) within 2 Hz."""
    import control
    c = defaults()
    c["controller"]["rates"], c["controller"]["observer"]["pose"] = "filter", "measured"
    loops, volts = pid_design_figures(c)
    pid, o = c["controller"]["pid"]["kinematic"], c["controller"]["observer"]
    s = control.tf("s")
    w, z, wc = 2 * math.pi * 500, 0.7, 2 * math.pi * 1000
    for j in (0, 2):
        a, b = o["accel_per_pose"][j], o["accel_per_u"][j]
        kp, ki, kd = pid["kp"][j], pid["ki"][j], pid["kd"][j]
        g = b / (s ** 2 - a) * wc / (s + wc)
        t = (kp + ki / s) * g / (1 + (kp + ki / s + kd * s * w ** 2 / (s ** 2 + 2 * z * w * s + w ** 2)) * g)
        f = np.logspace(0, 3, 3000)
        mag = np.abs(t(2j * np.pi * f))
        bw = f[np.nonzero(mag < 10 ** (-3 / 20))[0][0]]
        assert loops[j]["bandwidth_hz"] == pytest.approx(bw, abs=2.0)
        assert loops[j]["stable"] and 6.0 < loops[j]["gm_up_db"] < 15.0 and 35.0 < loops[j]["pm_deg"] < 50.0
    assert max(volts) > 1.0                  # round one's IA noise, as the sim shows it


def test_the_shipped_designs_have_their_margins_and_predicted_quiet():
    default_loops, default_volts = pid_design_figures(defaults())
    fast_loops, fast_volts = pid_design_figures(load(f"{REPO}/configs/pid_fast.yaml"))
    for loops in (default_loops, fast_loops):
        assert all(f["stable"] and f["gm_down_db"] >= 6.0 and f["gm_up_db"] >= 6.0 and f["pm_deg"] >= 35.0
                   for f in loops)
    assert min(f["bandwidth_hz"] for f in fast_loops) >= 100.0
    assert max(default_volts) < 0.5 and max(fast_volts) < 0.5


def test_the_filter_model_differentiates_at_low_frequency():
    r = filter_rates(2 * math.pi * 500, 0.7, 5e-5)
    z = np.exp(1j * 2 * math.pi * 10 * 5e-5)
    assert r(z)[1, 0] == pytest.approx(2j * math.pi * 10, rel=0.05)


def test_the_lqr_design_is_the_state_feedback_it_claims_and_hits_its_bandwidth():
    """maglevd.design.lqr_pid: the gains are python-control's dlqr of the augmented
    plant read as a PID, and the bisection puts the ideal loop's -3 dB point at the target."""
    import control
    from maglevd.design.lqr_pid import augmented_plant, closed_loop_bandwidth_hz, lqr_for_bandwidth, lqr_pid
    o = defaults()["controller"]["observer"]
    m, k, g, dt = 1.0, o["accel_per_pose"][2], o["accel_per_u"][2], 5e-5
    kp, ki, kd = lqr_pid(m, k, g, dt, 100.0, 1e-10)
    ad, bd = augmented_plant(m, k, g, dt)
    gain, _, poles = control.dlqr(ad, bd, np.diag([1e4, 1.0, 0.0]), np.array([[1e-10]]))
    assert (kp, ki, kd) == (gain[0, 1], gain[0, 0], gain[0, 2])
    assert np.all(np.abs(poles) < 1.0)                       # the discrete closed loop is stable
    kp, ki, kd, rho = lqr_for_bandwidth(m, k, g, dt, 66.0)
    assert closed_loop_bandwidth_hz(m, k, g, kp, ki, kd) == pytest.approx(66.0, rel=1e-3)


def test_the_shipped_lqr_config_is_what_the_script_prints_and_is_quieter_at_the_same_bandwidth():
    """configs/pid_lqr.yaml holds `design_gains.py --lqr 66`'s gains; on the linear model
    (observer, current loop) it reaches the default's bandwidth with less noise at rest,
    and pays in margin (the trade README's "LQR" paragraph states)."""
    import subprocess
    import sys
    import yaml
    out = subprocess.run([sys.executable, f"{REPO}/scripts/design_gains.py", "--lqr", "66"], capture_output=True,
                         text=True, check=True).stdout
    printed = yaml.safe_load(out)["controller"]["pid"]["kinematic"]
    lqr = load(f"{REPO}/configs/pid_lqr.yaml")
    assert {k: lqr["controller"]["pid"]["kinematic"][k] for k in ("kp", "ki", "kd")} == printed
    loops_lqr, volts_lqr = pid_design_figures(lqr)
    loops_pp, volts_pp = pid_design_figures(defaults())
    for a, b in zip(loops_lqr, loops_pp):
        assert a["bandwidth_hz"] == pytest.approx(b["bandwidth_hz"], abs=3.0)
        assert a["gm_down_db"] >= 6.0 and a["pm_deg"] >= 35.0
    assert all(v_lqr < 0.8 * v_pp for v_lqr, v_pp in zip(volts_lqr, volts_pp))


def test_the_adaptive_law_at_its_nominal_estimates_is_the_equivalent_pid():
    """adaptive_equivalent_pid: one step of the law at its initial estimates, with the
    adaptation off, commands -(kp - g_v) y - kd y' per DOF (the g_v share of kp comes
    through the disturbance estimate, v' = g_v s, as does ki = g_v lam); and the fast
    adaptive design has the margins and the bandwidth on the linear model."""
    from maglevd.controllers.adaptive import GAINS, S_EST, STATE, fill_gains, init_state
    from maglevd.controllers.adaptive_law import EST_DC, EST_LATERAL, EST_V, LAW_LAM, LAW_LAM1, N_EST, adaptive_law
    from maglevd.design.modal_loop import adaptive_design_figures, adaptive_equivalent_pid
    config = load(f"{REPO}/configs/adaptive_fast.yaml")
    kp, ki, kd = adaptive_equivalent_pid(config)
    gains, state = np.zeros(GAINS.size), np.zeros(STATE.size)
    fill_gains(config, gains)
    init_state(gains, state)
    law, est0, gamma = gains[GAINS.slice("law")], gains[GAINS.slice("initial")], gains[GAINS.slice("gamma")]
    dt = 1.0 / config["loop"]["rate_hz"]
    for d in range(5):
        est = state[S_EST:S_EST + N_EST].copy()
        est[EST_DC:] = 0.0                                # the cross terms are left out of the single loops
        pose, vel, s, u = np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5)
        pose[d], vel[d] = 1e-6, 1e-5
        adaptive_law(pose, vel, np.zeros(5), law, np.zeros(N_EST), est0, est, dt, s, u, (0.0,) * 5, 1.0, 1.0)
        g_v = gamma[EST_LATERAL + 3 * d + 2] if d < 2 else gamma[EST_V + d - 2]
        lam = law[LAW_LAM + d] if d < 2 else law[LAW_LAM1 + d - 2]
        assert u[d] == pytest.approx(-(kp[d] - g_v) * pose[d] - kd[d] * vel[d], rel=1e-9)
        assert ki[d] == pytest.approx(g_v * lam, rel=1e-12)
    loops, volts = adaptive_design_figures(config)
    assert all(f["stable"] and f["gm_down_db"] >= 6.0 and f["gm_up_db"] >= 6.0 and f["pm_deg"] >= 35.0
               for f in loops)
    assert min(f["bandwidth_hz"] for f in loops) >= 100.0 and max(volts) < 0.5
