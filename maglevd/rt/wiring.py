"""Wire a card, a controller and the preallocated buffers for the control cycle.

Used by `maglevd sim` (lockstep) and, later, the real-time daemon, so both run
exactly the same compiled cycle (maglevd.rt.cycle).
"""
from dataclasses import dataclass

import numpy as np

from hal.card import Card
from hal.channels import ChannelMap
from hal.sim_card import SimCard
from maglevd.controllers.registry import controller_module, make_arrays
from maglevd.rt.kinematics import geometry
from maglevd.safety.monitor import build_limits, new_state
from maglevd.rt.sample_row import RowLayout


@dataclass
class Loop:
    card: Card
    controller: object      # module with step(...), GAINS, STATE (maglevd.controllers)
    io: tuple
    ctrl: tuple
    safety: tuple           # (limits, state), maglevd.safety.monitor
    buf: tuple
    layout: RowLayout
    rate_hz: float

    @property
    def kernels(self):
        """(read_adc, write_dac, control): the first arguments of the cycle."""
        return self.card.read_adc, self.card.write_dac, self.controller.step


def make_card(config):
    """The configured I/O card backend, not yet opened."""
    channels = ChannelMap.from_config(config["hal"])
    if config["hal"]["backend"] == "sim":
        sim = config["sim"]
        return SimCard(channels, config["plant"], config["loop"]["rate_hz"], sim["substeps"], sim["seed"],
                       sim["events"], config["hal"]["card_watchdog_ms"] * 1e-3)
    raise ValueError(f"hal.backend: unknown backend {config['hal']['backend']!r}")


def make_loop(config, card):
    """Buffers and arrays of the cycle around an opened card."""
    ch = card.channels
    controller = controller_module(config)
    io = (ch.converter(), ch.adc_zero_v, ch.adc_scale, geometry(config["kinematics"]))
    buf = (np.zeros(ch.n_adc, np.int32), np.zeros(ch.n_adc), np.zeros(5), np.zeros(ch.n_dac),
           np.zeros(ch.n_dac, np.int32), np.zeros(card.n_aux))
    gains, state = make_arrays(config, controller)
    return Loop(card, controller, io, (gains, state), (build_limits(config), new_state()), buf,
                RowLayout(ch.n_adc, ch.n_dac, card.n_aux, controller.STATE.size), config["loop"]["rate_hz"])
