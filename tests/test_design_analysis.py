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
