"""Current allocation (maglevd/controllers/allocation.py): within the coils' limits,
the load's DOF kept before the others, the same numbers compiled and in plain Python."""
import numpy as np
import pytest

from maglevd.config.loader import defaults
from maglevd.controllers.allocation import allocate, modal_component
from maglevd.rt.kinematics import currents_from_modal, modal_from_currents

I_MAX = np.array(defaults()["controller"]["current_loop"]["current_limit"])
WEIGHTS = np.array(defaults()["controller"]["allocation"]["weights"])


def run(u, fn=allocate, weights=WEIGHTS):
    currents = np.zeros(5)
    currents_from_modal(u, currents)
    held = fn(u, I_MAX, weights, currents)
    return currents, held


def achieved(currents):
    out = np.zeros(5)
    modal_from_currents(currents, out)
    return out


def test_within_the_limits_it_is_the_inverse_of_eq_3_1():
    u = np.array([0.3, -0.2, 4.0, 0.5, -0.4])
    currents, held = run(u)
    assert held == 0
    assert np.allclose(achieved(currents), u, atol=1e-12)
    assert [modal_component(currents, d) for d in range(5)] == pytest.approx(list(u), abs=1e-12)


# the load asks for more front lift than IA can give (2.7 A), with some pitch and roll
HEAVY = np.array([0.0, 0.0, 16.0, 0.5, 4.0])


def test_a_saturated_levitator_hands_the_lift_to_the_others_and_keeps_z_when_z_comes_first():
    u = HEAVY
    plain = np.zeros(5)
    currents_from_modal(u, plain)
    assert plain[2] > I_MAX[2]                         # IA alone would be past its limit
    clipped = np.clip(plain, -I_MAX, I_MAX)
    currents, held = run(u, weights=np.array([10.0, 1.0, 100.0, 10.0, 1.0]))     # Z before phi before psi
    assert held >= 1 and np.all(np.abs(currents) <= I_MAX + 1e-12)
    got, lost = achieved(currents), achieved(clipped)
    # Z (the load) is delivered all but 1 % by IC and ID (clipped: 29 % short); psi gives way instead
    assert abs(got[2] - u[2]) < 0.01 * u[2] and abs(lost[2] - u[2]) > 0.25 * u[2]
    assert abs(got[4] - u[4]) > 10 * abs(got[2] - u[2])


def test_with_the_default_equal_vertical_weights_psi_is_not_given_up_for_z():
    """The default weighs Z, phi and psi alike (docs/controllers.md, Headroom): the least-squares
    shortfall is no larger than clipping IA leaves, and psi loses half of what it
    loses when Z comes first (where psi is reversed: 9.1 short of its 4.0)."""
    assert WEIGHTS[2] == WEIGHTS[3] == WEIGHTS[4]
    u = HEAVY
    plain = np.zeros(5)
    currents_from_modal(u, plain)
    currents, held = run(u)
    assert held >= 1 and np.all(np.abs(currents) <= I_MAX + 1e-12)
    got, lost = achieved(currents), achieved(np.clip(plain, -I_MAX, I_MAX))
    assert np.linalg.norm((got - u)[2:]) <= np.linalg.norm((lost - u)[2:]) + 1e-9
    first, _ = run(u, weights=np.array([10.0, 1.0, 100.0, 10.0, 1.0]))
    assert abs(got[4] - u[4]) < 0.6 * abs(achieved(first)[4] - u[4])


def test_a_saturated_stabilizer_keeps_x_before_theta():
    u = np.array([1.6, 0.6, 0.0, 0.0, 0.0])            # I2 = 1.1 A > 0.9
    currents, held = run(u)
    got = achieved(currents)
    assert held == 1 and np.all(np.abs(currents) <= I_MAX + 1e-12)
    assert abs(got[0] - u[0]) < abs(got[1] - u[1])


def test_everything_saturated_stays_at_the_limits():
    u = np.array([50.0, 50.0, 500.0, 80.0, -80.0])
    currents, held = run(u)
    assert np.all(np.abs(currents) <= I_MAX + 1e-12) and held >= 3


def test_compiled_and_plain_python_give_the_same_numbers():
    rng = np.random.default_rng(5)
    for _ in range(200):
        u = rng.normal(size=5) * np.array([1.0, 1.0, 12.0, 6.0, 6.0])
        a, ha = run(u)
        b, hb = run(u, allocate.py_func)
        assert ha == hb and np.array_equal(a, b)
