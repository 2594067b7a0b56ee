"""Fault scenarios (configs/faults/*.yaml, one test each), the card watchdog, and
the safe state they lead to."""
import glob
import json
import os

import numpy as np
import pytest

from hal.channels import ChannelMap
from hal.sim_card import WATCHDOG, WD_TRIPS, SimCard
from maglevd.config.loader import defaults, load
from maglevd.safety import faults
from maglevd.tools.offline_sim import run_sim
from tests.conftest import REPO
from tests.mcap_read import read_log

SCENARIOS = sorted(glob.glob(os.path.join(REPO, "configs", "faults", "*.yaml")))


def test_there_are_fault_scenarios():
    assert len(SCENARIOS) >= 7


@pytest.mark.parametrize("path", SCENARIOS, ids=[os.path.basename(p)[:-5] for p in SCENARIOS])
def test_fault_scenario(path, tmp_path):
    config = load(path)
    expect = config["scenario"]["expect_fault"]
    rate = config["loop"]["rate_hz"]
    injected_at = int(round(min(e["t"] for e in config["sim"]["events"]) * rate))
    out = tmp_path / "run.mcap"
    run_sim(config, 0.5, str(out), progress=False)
    events = read_log(out, "/maglev/event")
    fault_events = [e for e in events if e["kind"] == "fault"]
    samples = read_log(out, "/maglev/sample")
    dac = np.array([list(s.dac) for s in samples])
    if expect is None:               # a disturbance the controller must ride out
        assert fault_events == []
        truth = read_log(out, "/sim/truth")
        assert max(abs(m.Z) for m in truth) < 0.5e-3 and max(abs(m.X) for m in truth) < 0.5e-3
        return
    assert len(fault_events) == 1
    detail = json.loads(fault_events[0]["detail"])
    assert detail["cause"] == expect
    delay = detail["sample"] - injected_at
    assert 0 <= delay <= config["scenario"]["within_samples"], delay
    # the safe state: every amplifier input at 0 V from the sample that tripped on
    assert np.all(dac[detail["sample"]:] == 0)
    assert np.any(dac[:injected_at] != 0)          # it was controlling before
    assert fault_events[0]["t"] == pytest.approx(detail["sample"] / rate)


def test_card_watchdog_zeroes_the_outputs_when_the_loop_stops_writing():
    config = defaults()
    card = SimCard(ChannelMap.from_config(config["hal"]), config["plant"], 20000.0, 2, 0, [], watchdog_s=0.005)
    card.open()
    adc, aux = np.zeros(10, np.int32), np.zeros(card.n_aux)
    codes = np.array([0, 0, 1024, 0, 0], np.int32)             # 5 V on IA
    card.write_dac(card.device, 0.0, codes)
    card.read_adc(card.device, 0.004, adc, aux)                # within the timeout: still driven
    held = card.device[8]
    assert held[2] == pytest.approx(5.0) and aux[-1] == 0
    i_driven = card.stage[0][10 + 2]
    card.read_adc(card.device, 0.030, adc, aux)                # 30 ms without a write
    assert np.all(held == 0.0) and aux[-1] == 1 and card.device[WATCHDOG][WD_TRIPS] == 1
    assert abs(card.stage[0][10 + 2]) < 0.1 * abs(i_driven)    # the coil current decayed (L/R = 0.47 ms)
    card.write_dac(card.device, 0.031, codes)                  # the loop is back: outputs follow again
    card.read_adc(card.device, 0.032, adc, aux)
    assert held[2] == pytest.approx(5.0) and aux[-1] == 1


def test_safety_can_be_switched_off_for_controller_studies(tmp_path):
    config = load(SCENARIOS[0], ["safety.enabled=false"])
    out = tmp_path / "off.mcap"
    run_sim(config, 0.3, str(out), progress=False)
    assert not [e for e in read_log(out, "/maglev/event") if e["kind"] == "fault"]


@pytest.mark.parametrize("compiled", [True, False])
def test_the_coil_check_waits_its_time_not_its_samples(compiled):
    """After a stall the catch-up cycles come microseconds apart: a residual over
    40 of them (40 us) must not trip the 2 ms coil check, and one held for 2 ms of
    real time must (the daemon once faulted this way after a 3.8 ms host stall)."""
    from maglevd.safety import checks
    check = checks.coil_mismatch if compiled else checks.coil_mismatch.py_func
    r, ind = np.full(5, 10.0), np.full(5, 0.01)

    def run(dt, n):
        state = np.zeros(32)
        i_meas, volts = np.zeros(5), np.zeros(5)
        i_meas[2] = 1.0                                    # IA carries 1 A the model does not expect
        tripped = [check(i_meas, volts, r, ind, 5.0, 9.0, dt, 0.0, 0.05, 0.5, 2e-3, state, 0, 10, 20)
                   for _ in range(n)]
        return next((k for k, c in enumerate(tripped) if c >= 0), None), tripped
    first, _ = run(1e-6, 40)                              # a catch-up burst: 40 samples in 40 us
    assert first is None
    first, tripped = run(1e-4, 40)                        # 10 kHz: tripped once seen for 2 ms, on IA
    assert first == 20 and tripped[first] == 2
    first, _ = run(8e-3, 1)                               # one reading after an 8 ms stall: seen, not held
    assert first is None


@pytest.mark.parametrize("compiled", [True, False])
def test_the_coil_model_sees_the_card_watchdog_drive_0_v_through_a_stall(compiled):
    """A reading 8 ms after the last write, past the card's 5 ms watchdog: the card
    drove 0 V from 5 ms on, so the model's current has decayed as the coil's did
    (L/R = 0.47 ms), not held where the commanded 2 V drives it; with no card watchdog
    (card_timeout 0: a Comedi card holds its outputs) the model holds it."""
    from maglevd.safety import checks
    check = checks.coil_mismatch if compiled else checks.coil_mismatch.py_func
    r, ind, k_a = np.full(5, 8.017), np.full(5, 3.752e-3), 1.0
    volts = np.full(5, 2.0)

    def model_after_stall(card_timeout):
        state = np.zeros(32)
        state[10:15] = k_a * 2.0 / r                     # settled at the held command
        check(k_a * volts / r, volts, r, ind, k_a, 9.0, 8e-3, card_timeout, 0.05, 0.5, 2e-3, state, 0, 10, 20)
        return state[10:15]
    expect = k_a * 2.0 / r * np.exp(-r / ind * 3e-3)     # held to 5 ms, then 3 ms of decay
    assert model_after_stall(5e-3) == pytest.approx(expect, rel=1e-9)
    assert np.all(model_after_stall(5e-3) < 0.01 * k_a * 2.0 / r)
    assert model_after_stall(0.0) == pytest.approx(k_a * 2.0 / r, rel=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_coil_check_tolerates_a_coil_20_percent_off_its_model_but_not_an_open_one(compiled):
    """The coil check's limits on a coil the Monte Carlo can draw, R 20 % low and
    L 20 % high (time constant 1.5x the model's): healthy, it is not a fault
    under a command reversing every 1.5 ms or a held one; open, or with its
    amplifier stuck at the clamp, it trips within 3 ms of a held command (what
    the tolerance that scales with the larger current must still catch; the run
    that tripped without it is the next test)."""
    from maglevd.safety import checks
    check = checks.coil_mismatch if compiled else checks.coil_mismatch.py_func
    r, ind, k_a, dt = np.full(5, 8.017), np.full(5, 3.752e-3), 1.0, 5e-5
    r_true, ind_true = 0.8 * r, 1.2 * ind

    def reversing(s):
        return 9.0 if (s * dt) % 3e-3 < 1.5e-3 else -9.0

    def run(kind, command, n=600):
        state, i_true = np.zeros(32), np.zeros(5)
        for s in range(n):
            volts = np.full(5, command(s))
            i_true += dt * (k_a * volts - r_true * i_true) / ind_true     # the plant's coil (Euler, dt << L/R)
            i_meas = i_true.copy()
            if kind == "open":
                i_meas[:] = 0.0
            elif kind == "stuck":
                i_meas[:] = k_a * 9.0 / r_true
            if check(i_meas, volts, r, ind, k_a, 9.0, dt, 0.0, 0.05, 0.5, 2e-3, state, 0, 10, 20) >= 0:
                return s * dt
        return None
    assert run("healthy", reversing) is None
    assert run("healthy", lambda s: 2.0) is None
    for kind in ("open", "stuck"):
        t = run(kind, lambda s: 2.0)
        assert t is not None and t < 3e-3, (kind, t)


def test_a_pid_fast_monte_carlo_run_with_a_cool_slow_coil_is_not_faulted():
    """configs/pid_fast.yaml from the Table II offsets with 210 g, ID's coil 20 %
    below its model's R and 18 % above its L (run 61 of the fast PID's +-20 %
    Monte Carlo, seed 2026, its noise seed 941094759): the release drove ID through zero while its lagging
    current was 0.05 A + half the model's current away from the model for 2 ms,
    and the monitor latched coil_mismatch on ID at sample 149.  Its tolerance now
    scales with the larger of the measured and the modelled current."""
    from maglevd.campaign.run_one import simulate
    import yaml
    with open(os.path.join(REPO, "configs", "table2.yaml")) as f:
        init = yaml.safe_load(f)["plant"]["initial"]
    config = load(os.path.join(REPO, "configs", "pid_fast.yaml"),
                  [f"plant.initial.{k}={v}" for k, v in init.items()]
                  + ["plant.payload_mass=0.21007554702185022", "plant.magnet_br=0.982275813325925",
                     "plant.coil_resistance=[52.92438168744588, 41.98472994276169, 17.417999136659887, "
                     "6.856627064848618, 6.432046937470194]",
                     "plant.coil_inductance=[0.031607929532191104, 0.030029205487878602, 0.0074875729482136374, "
                     "0.004184652120453372, 0.0044269340497711486]",
                     "plant.sensor_offsets=[4.496893040830744e-06, -1.3768766325434883e-05, 3.3037614216757495e-06, "
                     "-1.9662864555874397e-05, -1.1133862374286629e-05]",
                     "sim.seed=941094759"])             # pid_fast.yaml ramps Z at 18 mm/s itself
    _, loop = simulate(config, 0.05)
    assert faults.describe(loop.safety[1]) is None
