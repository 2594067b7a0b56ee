"""`maglevd reset` re-levitates from wherever the 0 V safe state left the carrier:
each lateral stop it can rest on.  Lockstep, through the daemon's controller bank
(the same kernels and safety monitor as the daemon), with a reset as the daemon
does it: the monitor's try_reset and a fresh controller state, then a switch from
open loop to a levitating controller."""
import numpy as np
import pytest

from maglevd.config.loader import defaults
from maglevd.controllers import bank
from maglevd.controllers.table import NAMES
from maglevd.safety import faults
from maglevd.safety.monitor import S_LATCH, try_reset
from tests.conftest import run_rows

RATE = 10000.0


# which check latches first at the stop: travel, or (with travel slowed) the lateral sensor at
# its rail (range), or (with range slowed too) its code frozen at the rail (stuck)
CAUSES = {"travel": {}, "sensor_range": {"travel_samples": 10**6},
          "sensor_stuck": {"travel_samples": 10**6, "range_samples": 10**6}}


@pytest.mark.parametrize("controller", ["adaptive", "pid_kinematic"])
@pytest.mark.parametrize("cause", list(CAUSES))
@pytest.mark.parametrize("side", [+1, -1])
def test_reset_relevitates_from_each_lateral_stop(side, cause, controller):
    config = defaults()
    config["safety"].update(CAUSES[cause])
    config["loop"]["rate_hz"] = RATE
    config["plant"]["initial"]["X"] = side * 5e-4
    config["controller"]["type"] = "none"
    from hal.backends import make_card
    from maglevd.rt.wiring import make_loop
    card = make_card(config)
    card.open()
    loop = make_loop(config, card, live_switch=True)
    rows, _ = run_rows(config, int(0.6 * RATE), 0, loop)              # open loop: onto a stop, a fault, 0 V
    sstate = loop.safety[1]
    assert faults.NAMES[int(sstate[S_LATCH])] == cause
    truth = rows[:, loop.layout.aux]
    stop = config["plant"]["stop_lateral"]
    assert side * truth[-1, 0] > 0.9 * stop                           # resting on the stop on that side

    assert try_reset(loop.safety[0], sstate), f"reset refused on the {side:+d} stop ({cause})"
    gains, state = loop.ctrl
    target = NAMES.index(controller)
    _, fresh = bank.make_bank_arrays(config, active=target)
    state[:] = fresh
    gains[bank.ACTIVE] = target
    rows, _ = run_rows(config, int(1.5 * RATE), len(truth), loop)
    fault = rows[:, loop.layout.fault]
    assert not fault.any(), faults.NAMES[int(fault[fault != 0][0])]
    tail = rows[-int(0.3 * RATE):, loop.layout.aux]
    assert np.abs(tail[:, [0, 2]]).max() < 30e-6                      # back at the operating point


def test_a_coil_fault_can_be_reset_once_the_coil_is_back():
    """In the safe state the coil model sees the 0 V applied, not the controller's
    command (which would keep the residual, and the fault, for good)."""
    from hal.backends import make_card
    from maglevd.rt.wiring import make_loop
    config = defaults()
    config["loop"]["rate_hz"] = RATE
    config["controller"]["type"] = "adaptive"
    config["sim"]["events"] = [{"t": 0.2, "kind": "coil_open", "channel": 3, "value": 0.0, "duration": 0.05}]
    card = make_card(config)
    card.open()
    loop = make_loop(config, card, live_switch=True)
    rows, _ = run_rows(config, int(0.8 * RATE), 0, loop)
    assert faults.NAMES[int(loop.safety[1][S_LATCH])] == "coil_mismatch"
    assert try_reset(loop.safety[0], loop.safety[1])


@pytest.mark.parametrize("compiled", [True, False])
def test_a_lateral_rail_is_explained_by_the_stop_only_while_the_vertical_sensors_are_live(compiled):
    """A vertical sensor whose code repeated once is live (its noise spans a few
    codes); one unchanged for half the stuck check's time is not: then a lateral
    sensor at its rail is not explained by a stop, and a reset must wait."""
    from maglevd.safety.monitor import (L_STOP_LATERAL, L_STUCK_N, S_CHANNEL, S_LAST_GAP, S_STUCK, build_limits,
                                        cause_present, new_state)
    present = cause_present if compiled else cause_present.py_func
    config = defaults()
    lim, state = build_limits(config, 0.0), new_state()
    state[S_LATCH] = faults.SENSOR_STUCK
    state[S_CHANNEL] = 0                                     # h1, a lateral sensor
    state[S_LAST_GAP] = -lim[L_STOP_LATERAL]                 # at its rail: on the stop
    for j in (1, 3, 4):
        state[S_STUCK + j] = 1.0                             # each vertical code repeated once
    state[S_STUCK + 0] = lim[L_STUCK_N]                      # the lateral one has been stuck (at the rail)
    assert not present(lim, state)
    state[S_STUCK + 3] = 0.5 * lim[L_STUCK_N]                # a vertical sensor frozen for half the stuck time
    assert present(lim, state)
