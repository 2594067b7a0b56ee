"""Parking: the reference's rate limit steers the carrier onto its -X stop at a
contact speed of at most 2 mm/s (measured on the simulator's true pose), and
`maglevd stop` parks before the outputs go to 0 V."""
import copy
import json

import numpy as np
import pytest
import yaml

from hal.backends import make_card
from maglevd.config.loader import apply_override, defaults
from maglevd.controllers import bank
from maglevd.rt.wiring import make_loop
from maglevd.safety.monitor import S_HOLDOFF
from tests.conftest import cli, run_rows
from tests.mcap_read import read_log

RATE = 10000.0
STOP = 1.0e-3


def contact_speed(x, x_dot, stop=STOP, within=5e-6):
    """|X_dot| (m/s) when the true X first comes within `within` of the -X stop."""
    k = int(np.argmax(x <= -stop + within))
    assert x[k] <= -stop + within, f"never reached the stop (min X {x.min():.6f})"
    return abs(float(x_dot[k]))


def _levitating(kind="adaptive"):
    """The daemon's controller bank (this controller active) at 10 kHz, lockstep, 0.3 s after start."""
    config = defaults()
    config["loop"]["rate_hz"] = RATE
    config["controller"]["type"] = kind
    card = make_card(config)
    card.open()
    loop = make_loop(config, card, live_switch=True)
    rows0, _ = run_rows(config, int(0.3 * RATE), 0, loop)
    return config, loop, rows0


@pytest.mark.parametrize("kind", ["adaptive", "pid"])     # the PID's X integrator holds while X moves
def test_the_reference_rate_brings_the_carrier_onto_the_stop_slowly(kind):
    config, loop, rows0 = _levitating(kind)
    new = copy.deepcopy(config)
    apply_override(new, "controller.reference.X", -STOP, "test")
    apply_override(new, "controller.reference_rate.X", 1.5e-3, "test")
    gains, _ = bank.make_bank_arrays(new, active=int(loop.ctrl[0][bank.ACTIVE]))
    loop.ctrl[0][2:] = gains[2:]                                     # as a live gains change does
    loop.safety[1][S_HOLDOFF] = 1.2 * RATE                           # as the daemon's park does (CMD_HOLD_OFF)
    rows, _ = run_rows(config, int(1.2 * RATE), len(rows0), loop)
    truth = rows[:, loop.layout.aux]
    assert contact_speed(truth[:, 0], truth[:, 5]) <= 2e-3
    assert abs(truth[-1, 0] + STOP) < 20e-6                          # resting on it
    assert not rows[:, loop.layout.fault].any()


def test_stop_parks_the_carrier_on_its_stop_before_the_outputs_go_to_0_v(daemon_env):
    env = daemon_env
    cfg = yaml.safe_load(open(env["config"]))
    cfg["controller"] = {"type": "adaptive"}
    path = env["tmp"] / "park.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(env, "start", "--config", str(path), "--log", env["log"])
    assert r.returncode == 0, r.stderr
    assert f"log {env['log']}" in r.stdout                          # the file it really writes
    import time
    time.sleep(1.0)
    r = cli(env, "stop")
    assert r.returncode == 0, r.stdout + r.stderr
    events = [e for e in read_log(env["log"], "/maglev/event") if e["kind"] == "park"]
    assert events and json.loads(events[0]["detail"])["parked"], events
    truth = read_log(env["log"], "/sim/truth")
    x = np.array([m.X for m in truth])
    x_dot = np.array([m.X_dot for m in truth])
    speed = contact_speed(x, x_dot)
    # The daemon's plant runs on the wall clock: when the host stalls the loop (measured here:
    # 5-19 ms with the other core busy), the plant advances through the stall with the outputs
    # held, and the carrier drifts up to 9 mm/s.  Near the contact that is the host's landing,
    # not the park's (lockstep, above, holds 2 mm/s exactly): the loop's own timing log shows
    # the stall, and the landing must still be a landing (a reference step hits at ~0.1 m/s).
    t_contact = truth[int(np.argmax(x <= -STOP + 5e-6))].t
    timing = [m for m in read_log(env["log"], "/maglev/timing") if t_contact - 0.1 <= m.t <= t_contact]
    stall_us = max((m.lateness_us for m in timing), default=0.0)
    assert speed <= (2e-3 if stall_us < 1000.0 else 10e-3), (speed, stall_us)
    assert x[-1] <= -STOP + 20e-6                                    # it stayed on the stop at 0 V
    r = cli(env, "replay", env["log"], "--verify")                   # the park's hold-off and gains replay too
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout + r.stderr


def test_after_an_overrun_burst_the_carrier_is_parked_then_0_v_then_reset_relevitates():
    from maglevd.safety import faults
    from maglevd.safety.monitor import S_PARKED, latch, try_reset
    config, loop, rows0 = _levitating()
    latch(loop.safety[1], faults.OVERRUNS, -1, len(rows0) - 1)          # as the loop does after an overrun burst
    rows, _ = run_rows(config, int(1.5 * RATE), len(rows0), loop)
    truth = rows[:, loop.layout.aux]
    dac = rows[:, loop.layout.dac]
    assert contact_speed(truth[:, 0], truth[:, 5]) <= 2e-3
    assert loop.safety[1][S_PARKED] == 1.0 and np.all(dac[-100:] == 0)   # parked, then the safe state
    assert truth[-1, 0] <= -STOP + 20e-6
    assert try_reset(loop.safety[0], loop.safety[1])
    rows2, _ = run_rows(config, int(1.0 * RATE), len(rows0) + len(rows), loop)
    assert not rows2[:, loop.layout.fault].any()
    assert np.abs(rows2[-2000:, loop.layout.aux][:, 0]).max() < 30e-6       # back at the operating point
