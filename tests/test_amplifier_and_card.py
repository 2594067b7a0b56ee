"""Amplifier + coil (paper 001 eq. 8-9), the +-9 V clamp, and the card's converters."""
import numpy as np
import pytest

from hal.channels import ChannelMap, adc_codes_to_si, volts_to_code, volts_to_dac_codes
from hal.sim_card import SimCard
from sim_plant import layout as L
from sim_plant.stage import advance


def _card(config, **plant):
    config["plant"].update(plant)
    card = SimCard(ChannelMap.from_config(config["hal"]), config["plant"], 20000.0, 2, 0, [])
    card.open()
    return card


def _current_after(card, ch, volts, t):
    x, p, clock, events, cursor, rng, work, q = card.stage
    amp = np.zeros(5)
    amp[ch] = volts
    advance(x, p, clock, events, cursor, work, q, amp, t)
    return x[L.CUR + ch]


@pytest.mark.parametrize("ch", [L.I1, L.IA, L.IC])
def test_coil_step_has_time_constant_l_over_r(config, ch):
    card = _card(config, back_emf=False)
    derived = {k: v for k, (v, _, _) in card.derived.items()}
    name = L.COIL_NAMES[ch]
    tau = derived[f"L_{name}"] / derived[f"R_{name}"]
    final = config["plant"]["amplifier_gain"] * 1.0 / derived[f"R_{name}"]
    i_tau = _current_after(card, ch, 1.0, tau)
    step = card.stage[2][1]
    # sampled at the last whole step before tau
    t_sampled = card.stage[2][0]
    assert t_sampled <= tau < t_sampled + step
    assert i_tau / final == pytest.approx(1.0 - np.exp(-t_sampled / tau), rel=1e-6)
    i_end = _current_after(card, ch, 1.0, 20 * tau)
    assert i_end / final == pytest.approx(1.0, rel=1e-6)


def test_amplifier_input_clamps_at_9_volts(config):
    card = _card(config, back_emf=False)
    r = card.derived["R_IC"][0]
    i_end = _current_after(card, L.IC, 10.0, 0.05)            # asked for 10 V
    assert i_end == pytest.approx(config["plant"]["amplifier_gain"] * 9.0 / r, rel=1e-9)
    card2 = _card(config, back_emf=False)
    assert _current_after(card2, L.IC, -9.5, 0.05) == pytest.approx(-i_end, rel=1e-9)


def test_dac_has_4096_levels_and_adc_65536(config):
    ch = ChannelMap.from_config(config["hal"])
    conv = ch.converter()
    volts = np.linspace(-12, 12, 400001)
    dac = np.zeros(volts.shape[0], np.int32)
    volts_to_dac_codes(volts, conv, dac)
    assert len(np.unique(dac)) == 4096 and dac.min() == -2048 and dac.max() == 2047
    adc = np.array([volts_to_code(v, conv[0], conv[1], conv[2]) for v in np.linspace(-10.5, 10.5, 300001)])
    assert len(np.unique(adc)) == 65536 and adc.min() == -32768 and adc.max() == 32767
    # ADC scaling: a gap sensor at 1.5 V reads +0.5 mm from the neutral point
    codes = np.zeros(10, np.int32)
    codes[0] = volts_to_code(1.5, conv[0], conv[1], conv[2])
    si = np.zeros(10)
    adc_codes_to_si(codes, conv, ch.adc_zero_v, ch.adc_scale, si)
    assert si[0] == pytest.approx(0.5e-3, abs=ch.adc_lsb_v * 1e-3)


def test_dac_code_reaches_the_amplifier_as_volts(config):
    card = _card(config)
    codes = np.array([0, 0, 1024, 0, -2048], np.int32)
    card.write_dac(card.device, 0.0, codes)
    held = card.device[8]
    assert held[2] == pytest.approx(5.0) and held[4] == pytest.approx(-10.0)


def test_wall_clock_times_advance_the_plant_by_the_elapsed_time(config):
    """Irregular access times (as the daemon's real clock gives) integrate in whole steps."""
    card = _card(config)
    adc, aux = np.zeros(10, np.int32), np.zeros(card.n_aux)
    step = card.stage[2][1]
    for t in (1.3e-5, 3.7e-5, 3.7e-5, 2.1e-4, 1.000123):
        card.read_adc(card.device, t, adc, aux)
        t_plant = card.stage[2][0]
        assert t - step < t_plant <= t + 1e-12
