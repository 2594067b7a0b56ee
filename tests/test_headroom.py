"""Headroom for a payload: from paper 000's Table II offsets, 90 % of the static limit
the actuators allow is held without a fault by both controllers (the allocation and
the soft start); a payload put on mid-run is learnt by the PID's load feedforward."""
import numpy as np
import pytest

from maglevd.config.loader import apply_override, defaults, load
from maglevd.safety import faults
from sim_plant.static_load import static_payload_limit
from tests.conftest import REPO, run_rows


def static_limit_kg():
    c = defaults()
    return static_payload_limit(c["plant"], c["controller"]["current_loop"]["current_limit"])[0]


@pytest.mark.parametrize("kind", ["pid", "adaptive"])
def test_ninety_percent_of_the_static_limit_is_held_from_the_table2_offsets(kind):
    payload = 0.9 * static_limit_kg()
    config = load(f"{REPO}/configs/table2.yaml", [f"controller.type={kind}", f"plant.payload_mass={payload}"])
    rows, loop = run_rows(config, 16000)                   # 0.8 s, the safety monitor on
    assert faults.describe(loop.safety[1]) is None
    z = rows[-2000:, loop.layout.aux][:, 2]                # true Z over the last 0.1 s: at its reference
    assert np.abs(z).max() < 2e-5


def test_without_the_allocation_and_the_soft_start_the_pid_drops_it():
    """What the two bring: the round-one behaviour (each coil clipped alone, the
    reference a step) trips sensor_range with the same payload."""
    payload = 0.9 * static_limit_kg()
    over = ["controller.type=pid", f"plant.payload_mass={payload}", "controller.allocation.enabled=false"]
    over += [f"controller.reference_rate.{d}=0" for d in ("X", "Z", "phi", "psi")]
    rows, loop = run_rows(load(f"{REPO}/configs/table2.yaml", over), 16000)
    assert faults.describe(loop.safety[1])["cause"] == "sensor_range"


def _payload_put_on(feedforward):
    """(peak |Z| in m, ms until |Z| stays within 10 % of that peak) after 300 g is put on at rest."""
    c = load(f"{REPO}/configs/default.yaml", ["controller.type=pid", f"controller.observer.load_feedforward={feedforward}"])
    apply_override(c, "sim.events", [{"t": 0.2, "kind": "payload_step", "channel": 0, "value": 0.3}], "test")
    rows, loop = run_rows(c, 12000)
    z = rows[4000:, loop.layout.aux][:, 2]
    out = np.nonzero(np.abs(z) > 0.1 * np.abs(z).max())[0]
    return np.abs(z).max(), (out[-1] + 1) / 20.0


def test_the_load_feedforward_lowers_the_dip_of_a_payload_put_on():
    """With the feedforward the dip is smaller; both are back within tens of ms (the
    integrator alone is quicker to the 10 % band: docs/controllers.md, "Headroom")."""
    (peak_ff, ms_ff), (peak, ms) = _payload_put_on("true"), _payload_put_on("false")
    assert peak_ff < 0.95 * peak, (peak_ff, peak)
    assert ms_ff < 60.0 and ms < 60.0, (ms_ff, ms)


def test_with_250_g_the_adaptive_laws_x_overshoots_no_more_than_half_again_its_empty_figure():
    """From the Table II offsets: X's b_hat scaled by the mass the Z load implies
    (controller.adaptive.mass_from_load) keeps X's overshoot with 250 g within 1.5x
    the empty one; the paper's law, adapting b_hat on the X error alone, does not."""
    from maglevd.campaign.run_one import metrics_row
    over = {}
    for payload, mass_from_load in ((0.0, "true"), (0.25, "true"), (0.25, "false")):
        config = load(f"{REPO}/configs/table2.yaml", ["controller.type=adaptive", f"plant.payload_mass={payload}",
                                                      f"controller.adaptive.mass_from_load={mass_from_load}"])
        rows, loop = run_rows(config, 8000)
        m = metrics_row(rows, loop, config)
        assert m["fault"] == "none"
        over[(payload, mass_from_load)] = m["overshoot.X"]
    assert over[(0.25, "true")] <= 1.5 * over[(0.0, "true")] < over[(0.25, "false")]


def test_with_250_g_the_adaptive_laws_z_overshoots_no_more_than_half_again_its_empty_figure():
    """From the Table II offsets: Z's load estimate adapting 3x faster just after the
    release (controller.adaptive.load_gain_start, relaxing over 0.1 s) keeps Z's
    overshoot (true pose) with 250 g within 1.5x the empty one; at gamma v3 from the
    start the load estimate rings at the ramp's end and Z overshoots more."""
    from maglevd.tools.metrics import overshoot
    over = {}
    for payload, start in ((0.0, 3.0), (0.25, 3.0), (0.25, 1.0)):
        config = load(f"{REPO}/configs/table2.yaml", ["controller.type=adaptive", f"plant.payload_mass={payload}",
                                                      f"controller.adaptive.load_gain_start={start}"])
        rows, loop = run_rows(config, 8000)
        assert faults.describe(loop.safety[1]) is None
        over[(payload, start)] = overshoot(rows[:, loop.layout.aux][:, 2])[0]
    assert over[(0.25, 3.0)] <= 1.5 * over[(0.0, 3.0)] < over[(0.25, 1.0)], over
