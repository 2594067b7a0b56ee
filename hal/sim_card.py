"""The simulated card: a 16-bit ADC and a 12-bit DAC wired to the simulated stage.

The DAC drives the five amplifier inputs; the ADC reads the five gap sensors
and the five current monitors (sim_plant.stage.read_sensors order).  Each call
first advances the stage to the call's time with the previous outputs held, so
the same kernels serve lockstep simulation (t = k / rate) and wall-clock
operation (t = the real time of the access).
"""
import numpy as np
from numba import njit

from hal.rt_clock import monotonic_ns
from hal.card import Card
from hal.channels import ADC_LSB, ADC_MAX, ADC_MIN, DAC_LSB, volts_to_code
from sim_plant.build import build_stage
from sim_plant.layout import N_COIL, N_SENSOR, P_ADC_GLITCH, P_CARD_HANG
from sim_plant.stage import N_TRUTH, advance, read_sensors, truth

# device tuple: the eight stage arrays, then the card's own
HELD_V, CONV, VOLTS, CLOCK_SCRATCH, WATCHDOG = 8, 9, 10, 11, 12
WD_TIMEOUT, WD_LAST_WRITE, WD_TRIPS = 0, 1, 2
N_AUX = N_TRUTH + 1          # the true state, then the card watchdog's trip count


@njit(nogil=True)
def _advance(dev, t):
    """Advance the stage to t; if the loop stopped writing for longer than the
    card watchdog's timeout, the outputs went to 0 V at that moment."""
    x, p, clock, events, cursor, rng, work, q, held, conv, volts, ts, wd = dev
    timeout = wd[WD_TIMEOUT]
    if timeout > 0.0 and t - wd[WD_LAST_WRITE] > timeout:
        fire_at = wd[WD_LAST_WRITE] + timeout
        if fire_at > clock[0]:
            advance(x, p, clock, events, cursor, work, q, held, fire_at)
        tripped = False
        for k in range(N_COIL):
            if held[k] != 0.0:
                tripped = True
            held[k] = 0.0
        if tripped:
            wd[WD_TRIPS] += 1.0
        wd[WD_LAST_WRITE] = t          # one trip per silence
    advance(x, p, clock, events, cursor, work, q, held, t)


@njit(nogil=True)          # not cached: it calls clock_gettime through ctypes
def _hang(p, ts):
    """A 'card_hang' scenario: stop answering for p[P_CARD_HANG] s of wall time."""
    end = monotonic_ns(ts) + int(p[P_CARD_HANG] * 1e9)
    p[P_CARD_HANG] = 0.0
    while monotonic_ns(ts) < end:
        pass


@njit(nogil=True)
def sim_read_adc(dev, t, adc_codes, aux):
    x, p, clock, events, cursor, rng, work, q, held, conv, volts, ts, wd = dev
    _advance(dev, t)
    if p[P_CARD_HANG] > 0.0:
        _hang(p, ts)
    read_sensors(x, p, rng, clock[0], volts)
    for j in range(N_SENSOR + N_COIL):
        adc_codes[j] = volts_to_code(volts[j], conv[ADC_LSB], conv[ADC_MIN], conv[ADC_MAX])
    g = int(p[P_ADC_GLITCH])
    if g >= 0:                                   # injected ADC glitch
        adc_codes[g] = int(min(max(adc_codes[g] + p[P_ADC_GLITCH + 1], conv[ADC_MIN]), conv[ADC_MAX]))
        if p[P_ADC_GLITCH + 2] < 0.0 or clock[0] > p[P_ADC_GLITCH + 2]:
            p[P_ADC_GLITCH] = -1.0
    truth(x, aux)
    aux[N_TRUTH] = wd[WD_TRIPS]


@njit(nogil=True)
def sim_write_dac(dev, t, dac_codes):
    x, p, clock, events, cursor, rng, work, q, held, conv, volts, ts, wd = dev
    _advance(dev, t)
    for k in range(N_COIL):
        held[k] = dac_codes[k] * conv[DAC_LSB]
    wd[WD_LAST_WRITE] = t


@njit(nogil=True)
def sim_safe_output(dev, t):
    x, p, clock, events, cursor, rng, work, q, held, conv, volts, ts, wd = dev
    _advance(dev, t)
    for k in range(N_COIL):
        held[k] = 0.0


class SimCard(Card):
    read_adc = staticmethod(sim_read_adc)
    write_dac = staticmethod(sim_write_dac)
    safe_output = staticmethod(sim_safe_output)
    n_aux = N_AUX

    def __init__(self, channels, plant, rate_hz, substeps, seed, events, watchdog_s=0.0):
        super().__init__(channels)
        if channels.n_adc != N_SENSOR + N_COIL or channels.n_dac != N_COIL:
            raise ValueError(f"the sim card has {N_SENSOR + N_COIL} ADC and {N_COIL} DAC channels")
        self._args = (plant, rate_hz, substeps, seed, events)
        self.watchdog_s = watchdog_s
        self.derived = None

    def open(self):
        stage, self.derived = build_stage(*self._args)
        self.device = stage + (np.zeros(N_COIL), self.channels.converter(), np.zeros(N_SENSOR + N_COIL),
                               np.zeros(2, dtype=np.int64), np.array([self.watchdog_s, 0.0, 0.0]))

    @property
    def stage(self):
        """The stage arrays (state, params, clock, ...) for inspection and tests."""
        return self.device[:8]
