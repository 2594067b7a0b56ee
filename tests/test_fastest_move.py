"""The fastest vertical move the coils allow (sim_plant/fastest_move.py): the
bang-bang solution against its closed form, and on the plant against the static
limit it is built from."""
import math

import pytest

from maglevd.config.loader import load
from sim_plant.fastest_move import fastest_vertical_move, time_to_rest, vertical_payload_range
from sim_plant.static_load import static_payload_limit
from tests.conftest import REPO


def test_constant_accelerations_give_the_closed_form_bang_bang_time():
    """Down at b, then braking at a: b t1 = a t2 and h = (b t1^2 + a t2^2) / 2."""
    h, a, b = 4.5e-4, 2.0, 5.0
    t1 = math.sqrt(2 * h * a / (b * (a + b)))
    assert time_to_rest(h, lambda z: -b, lambda z: a) == pytest.approx(t1 * (1 + b / a), rel=2e-3)
    # a stronger brake is faster; no brake at all cannot come to rest
    assert time_to_rest(h, lambda z: -b, lambda z: 2 * a) < time_to_rest(h, lambda z: -b, lambda z: a)
    assert time_to_rest(h, lambda z: -b, lambda z: 0.0) is None


def test_on_the_plant_a_heavier_carrier_is_slower_and_one_beyond_the_static_limit_never_rests():
    config = load(f"{REPO}/configs/table2.yaml")
    plant, limit = config["plant"], config["controller"]["current_loop"]["current_limit"]
    kg, _, _ = static_payload_limit(plant, limit)
    least, most = vertical_payload_range(plant, limit, 0.0)
    assert most == pytest.approx(kg, abs=2e-4) and least < 0.0
    z0 = plant["initial"]["Z"]
    times = [fastest_vertical_move(plant, limit, m, z0) for m in (0.0, 0.2, 0.4)]
    assert 0.005 < times[0] < times[1] < times[2] < 0.2, times
    assert fastest_vertical_move(plant, limit, kg + 0.01, z0) is None
