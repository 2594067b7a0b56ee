"""The simulated card: a 16-bit ADC and a 12-bit DAC wired to the simulated stage.

The DAC drives the five amplifier inputs; the ADC reads the five gap sensors
and the five current monitors (sim_plant.stage.read_sensors order).  Each call
first advances the stage to the call's time with the previous outputs held, so
the same kernels serve lockstep simulation (t = k / rate) and wall-clock
operation (t = the real time of the access).
"""
from collections import namedtuple

import numpy as np

from hal.kernel_jit import inlined_kernel_jit, kernel_jit
from hal.card import Card
from hal.channels import ADC_LSB, ADC_MAX, ADC_MIN, DAC_LSB, ChannelMap, volts_to_code
from hal.rt_clock import monotonic_ns
from hal.stage_names import COIL_NAMES, DOF_NAMES, N_COIL, N_SENSOR
from sim_plant.build import build_stage
from sim_plant.layout import P_ADC_GLITCH, P_CARD_HANG
from sim_plant.stage import N_TRUTH, advance, read_sensors, truth

# the device: the eight stage arrays (sim_plant.stage), then the card's own
SimDevice = namedtuple("SimDevice", (
    "x", "p", "clock", "events", "cursor", "rng", "work", "q",     # the stage
    "held",             # float64[5]  amplifier inputs the DAC holds (V)
    "conv",             # float64[6]  converter scaling (hal.channels)
    "volts",            # float64[10] scratch: the ADC input voltages
    "ts",               # int64[2]    scratch timespec for clock_gettime
    "wd",               # float64[3]  card watchdog: timeout, last write, trips
))
HELD_V, CONV, VOLTS, CLOCK_SCRATCH, WATCHDOG = range(8, 13)
WD_TIMEOUT, WD_LAST_WRITE, WD_TRIPS = 0, 1, 2
# what read_adc logs beside each sample: the true state (sim_plant.stage.truth), then the watchdog's trips
TRUTH_FIELDS = (tuple((n, 1) for n in DOF_NAMES) + tuple((n + "_dot", 1) for n in DOF_NAMES)
                + (("i", len(COIL_NAMES)), ("card_watchdog_trips", 1)))


@inlined_kernel_jit
def _advance(dev, t):
    """Advance the stage to t; if the loop stopped writing for longer than the
    card watchdog's timeout, the outputs went to 0 V at that moment."""
    wd, held = dev.wd, dev.held
    timeout = wd[WD_TIMEOUT]
    if timeout > 0.0 and t - wd[WD_LAST_WRITE] > timeout:
        fire_at = wd[WD_LAST_WRITE] + timeout
        if fire_at > dev.clock[0]:
            advance(dev.x, dev.p, dev.clock, dev.events, dev.cursor, dev.work, dev.q, held, fire_at)
        tripped = False
        for k in range(N_COIL):
            if held[k] != 0.0:
                tripped = True
            held[k] = 0.0
        if tripped:
            wd[WD_TRIPS] += 1.0
        wd[WD_LAST_WRITE] = t          # one trip per silence
    advance(dev.x, dev.p, dev.clock, dev.events, dev.cursor, dev.work, dev.q, held, t)


@kernel_jit
def _hang(p, ts):
    """A 'card_hang' scenario: stop answering for p[P_CARD_HANG] s of wall time."""
    end = monotonic_ns(ts) + int(p[P_CARD_HANG] * 1e9)
    p[P_CARD_HANG] = 0.0
    while monotonic_ns(ts) < end:
        pass


@inlined_kernel_jit
def sim_read_adc(dev, t, adc_codes, aux):
    p, conv, volts = dev.p, dev.conv, dev.volts
    _advance(dev, t)
    if p[P_CARD_HANG] > 0.0:
        _hang(p, dev.ts)
    read_sensors(dev.x, p, dev.rng, dev.clock[0], volts)
    for j in range(N_SENSOR + N_COIL):
        adc_codes[j] = volts_to_code(volts[j], conv[ADC_LSB], conv[ADC_MIN], conv[ADC_MAX])
    g = int(p[P_ADC_GLITCH])
    if g >= 0:                                   # injected ADC glitch
        adc_codes[g] = int(min(max(adc_codes[g] + p[P_ADC_GLITCH + 1], conv[ADC_MIN]), conv[ADC_MAX]))
        if p[P_ADC_GLITCH + 2] < 0.0 or dev.clock[0] > p[P_ADC_GLITCH + 2]:
            p[P_ADC_GLITCH] = -1.0
    truth(dev.x, aux)
    aux[N_TRUTH] = dev.wd[WD_TRIPS]
    return 0


@inlined_kernel_jit
def sim_write_dac(dev, t, dac_codes):
    _advance(dev, t)
    for k in range(N_COIL):
        dev.held[k] = dac_codes[k] * dev.conv[DAC_LSB]
    dev.wd[WD_LAST_WRITE] = t
    return 0


@kernel_jit
def sim_safe_output(dev, t):
    _advance(dev, t)
    for k in range(N_COIL):
        dev.held[k] = 0.0
    return 0


class SimCard(Card):
    read_adc = staticmethod(sim_read_adc)
    write_dac = staticmethod(sim_write_dac)
    safe_output = staticmethod(sim_safe_output)
    aux_fields = TRUTH_FIELDS
    aux_topic = "/sim/truth"
    aux_message = "maglevd.SimTruth"

    def __init__(self, channels, plant, rate_hz, substeps, seed, events, watchdog_s=0.0, magnetics="per_stage"):
        super().__init__(channels)
        if channels.n_adc != N_SENSOR + N_COIL or channels.n_dac != N_COIL:
            raise ValueError(f"the sim card has {N_SENSOR + N_COIL} ADC and {N_COIL} DAC channels")
        self._args = (plant, rate_hz, substeps, seed, events, magnetics)
        self.watchdog_s = watchdog_s
        self.derived = None

    @property
    def output_timeout_s(self):
        return self.watchdog_s

    @classmethod
    def from_config(cls, config):
        sim = config["sim"]
        return cls(ChannelMap.from_config(config["hal"]), config["plant"], config["loop"]["rate_hz"], sim["substeps"],
                   sim["seed"], sim["events"], config["hal"]["card_watchdog_ms"] * 1e-3, sim["magnetics"])

    def open(self):
        stage, self.derived = build_stage(*self._args)
        self.device = SimDevice(*stage, held=np.zeros(N_COIL), conv=self.channels.converter(),
                                volts=np.zeros(N_SENSOR + N_COIL), ts=np.zeros(2, dtype=np.int64),
                                wd=np.array([self.watchdog_s, 0.0, 0.0]))

    @property
    def stage(self):
        """The stage arrays (state, params, clock, ...) for inspection and tests."""
        return self.device[:8]


if SimCard.aux_size() != N_TRUTH + 1:
    raise ImportError("hal.sim_card.TRUTH_FIELDS does not match sim_plant.stage.truth")
