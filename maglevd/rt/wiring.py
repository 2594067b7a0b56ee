"""The one wiring path: a validated config (and an opened card) in, everything
the compiled cycle runs on out.  Used by `maglevd sim` (lockstep), the
real-time daemon and `maglevd replay --verify`, so all three run exactly the
same compiled cycle (maglevd.rt.cycle) on the same arrays.

    loop = make_loop(config, card, live_switch=False)
    loop.entry            the cycle's entry points: run_realtime, run_lockstep,
                          run_lockstep_columns, recompute_dac
    loop.io, .ctrl, .safety, .buf     the arrays of maglevd.rt.cycle
    loop.layout           the sample row (maglevd.rt.sample_row)
    loop.logged           the controllers whose state the log records

live_switch=False runs the configured controller alone; True runs the bank
of every controller (controllers.bank) for the daemon's bumpless `switch`.
"""
from dataclasses import dataclass

import numpy as np

from hal.backends import make_card
from hal.card import Card
from hal.channels import ChannelMap
from maglevd.controllers.registry import controller_entry, has_common_state, make_arrays
from maglevd.controllers.table import CONTROLLERS
from maglevd.rt import shared as sh
from maglevd.rt.entry import entry_points
from maglevd.rt.kinematics import geometry
from maglevd.rt.sample_row import LoggedController, RowLayout
from maglevd.safety.monitor import build_limits, new_state


@dataclass
class Loop:
    card: Card | None
    channels: ChannelMap
    control: object         # the controller kernel: a module's step, or bank.step
    io: tuple               # (conv, adc_zero_v, adc_scale, geometry)
    ctrl: tuple             # (gains, state)
    safety: tuple           # (limits, state), maglevd.safety.monitor
    buf: tuple              # (adc_codes, si, pose, amp_volts, dac_codes, aux) scratch
    layout: RowLayout
    rate_hz: float
    logged: list            # LoggedController: name, state layout, offset in ctrl, bank index
    live_switch: bool
    _entry: object = None

    @property
    def entry(self):
        """The cycle's cacheable entry points for this card and controller
        (maglevd.rt.entry): run_realtime, run_lockstep, run_lockstep_columns,
        recompute_dac."""
        if self._entry is None:
            self._entry = entry_points(self.card, self.control)
        return self._entry

    def state_offsets(self):
        """Bank index -> offset in the ctrl block of each controller with the common state
        (reference, current commands), for telemetry."""
        return {c.index: c.offset for c in self.logged if has_common_state(CONTROLLERS[c.index].module)}


def make_loop(config, card=None, live_switch=False):
    """Arrays and kernels of the cycle around an opened card (or, for verify,
    none: the channel map comes from the config and nothing is read)."""
    ch = card.channels if card is not None else ChannelMap.from_config(config["hal"])
    n_aux = card.n_aux if card is not None else 0
    card_timeout_s = (card if card is not None else make_card(config)).output_timeout_s    # verify: from the config
    entry = controller_entry(config)
    if live_switch:
        from maglevd.controllers import bank     # here: 26 ms of every other process's start
        gains, state = bank.make_bank_arrays(config)
        control = bank.step
        logged = [LoggedController(c.name, c.module.STATE, bank.S_BOUNDS[k], k)
                  for k, c in enumerate(CONTROLLERS) if c.logged]
    else:
        gains, state = make_arrays(config, entry.module)
        control = entry.module.step
        logged = [LoggedController(entry.name, entry.module.STATE, 0, CONTROLLERS.index(entry))] if entry.logged else []
    io = (ch.converter(), ch.adc_zero_v, ch.adc_scale, geometry(config["kinematics"]))
    buf = (np.zeros(ch.n_adc, np.int32), np.zeros(ch.n_adc), np.zeros(5), np.zeros(ch.n_dac),
           np.zeros(ch.n_dac, np.int32), np.zeros(n_aux))
    return Loop(card, ch, control, io, (gains, state), (build_limits(config, card_timeout_s), new_state()), buf,
                RowLayout(ch.n_adc, ch.n_dac, n_aux, state.shape[0]), config["loop"]["rate_hz"], logged, live_switch)


def loop_params(config, max_cycles, rt_throttled):
    """The real-time loop's params (maglevd.rt.shared.PARAMS).  rt_throttled: the
    kernel's RT throttling is on, so the loop must sleep half of every period."""
    d = config["daemon"]
    rate = config["loop"]["rate_hz"]
    p = np.zeros(sh.N_PARAMS, dtype=np.int64)
    p[sh.P_PERIOD_NS] = int(round(1e9 / rate))
    spin_us = (0.5 if rt_throttled else 0.9) * 1e6 / rate if d["spin_us"] is None else d["spin_us"]
    p[sh.P_SPIN_NS] = int(spin_us * 1000)
    p[sh.P_POLICY] = sh.POLICY_SKIP if d["overrun_policy"] == "skip" else sh.POLICY_CATCH_UP
    p[sh.P_FAULT_AFTER] = d["fault_after_overruns"]
    p[sh.P_GRACE] = int(d["grace_s"] * rate)
    p[sh.P_MAX_CYCLES] = max_cycles
    p[sh.P_NOTIFY_FD], p[sh.P_NOTIFY_EVERY], p[sh.P_ONE] = -1, 1, 1     # set by the telemetry publisher
    return p
