"""Scenario events and floor vibration in the simulated stage."""
import numpy as np
import pytest

from sim_plant import layout as L
from tests.conftest import run_rows


def test_sensor_offset_event_shifts_that_sensor_only(config):
    config["plant"]["sensor_noise"] = 0.0
    config["sim"]["events"] = [{"t": 0.05, "kind": "sensor_offset", "channel": 3, "value": 20e-6}]
    rows, loop = run_rows(config, 2000)
    adc = rows[:, loop.layout.adc]
    lsb_m = loop.card.channels.adc_lsb_v / config["plant"]["sensor_gain"]
    jump = adc[1100] - adc[900]          # the carrier barely moves in 10 ms
    assert jump[3] * lsb_m == pytest.approx(20e-6, abs=2 * lsb_m)
    assert np.all(np.abs(jump[[0, 1, 2, 4]]) * lsb_m < 2e-6)


def test_resistance_drift_lowers_the_current_of_that_coil(config):
    config["plant"]["back_emf"] = False
    config["sim"]["events"] = [{"t": 0.0, "kind": "resistance_drift", "channel": 3, "value": 0.5}]
    card_rows, loop = run_rows(config, 10)
    x, p, clock, events, cursor, rng, work, q = loop.card.stage
    from sim_plant.stage import advance
    amp = np.zeros(5)
    amp[L.IC] = 1.0
    advance(x, p, clock, events, cursor, work, q, amp, 0.2)
    i_02 = x[L.CUR + L.IC]
    advance(x, p, clock, events, cursor, work, q, amp, 1.0)
    i_10 = x[L.CUR + L.IC]
    r0 = p[L.P_R + L.IC]
    k_a = config["plant"]["amplifier_gain"]
    # R(t) = R0 (1 + 0.5 t): the current follows K_A u / R(t) (tau << 0.2 s)
    assert i_02 == pytest.approx(k_a / (r0 * 1.1), rel=2e-3)
    assert i_10 == pytest.approx(k_a / (r0 * 1.5), rel=2e-3)


def test_floor_vibration_moves_the_carrier_relative_to_the_tracks(config):
    config["plant"]["floor_vibration"].update(amplitude_z=50e-6, frequency_hz=5.0)
    rows, loop = run_rows(config, 8000)
    z = rows[:, loop.layout.aux][:, L.Z]
    assert 1e-6 < np.abs(z).max() < 1e-3
