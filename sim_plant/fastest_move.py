"""How fast the coils could bring a loaded carrier down from an offset to rest at
the operating point: a lower bound on any controller's vertical settling.

One DOF, Z, the others at their setpoints.  At each height z the vertical force
the coils can make while holding every other DOF still is a range (the holding
currents are affine in the load, sim_plant.static_load.payload_capacity): from
the largest "payload" the coils can carry there to the most negative one, each
coil within its current limit.  The fastest move from z0 at rest to 0 at rest is
then bang-bang (Pontryagin, a double integrator with a state-dependent force
range): the least upward force until the carrier meets the braking curve, the
most upward force from there on.  Everything left out (the current loops' lag,
the amplifier's clamp, the other DOFs' own offsets taking coil current) can
only make a real move slower, so the figure is a lower bound for a move to
rest at 0 that keeps the other DOFs still.  It is not one on a 2 % settling
time (the band is reached sooner than 0) nor for a move that lets the other
DOFs swing: sim_plant.fastest_settle estimates that one.
"""
import numpy as np

from sim_plant.build import derive
from sim_plant.static_load import payload_range

GRAVITY = 9.81          # m/s^2


def vertical_payload_range(plant, current_limit, z):
    """(least, most) payload kg the coils can hold still at height z (m, the other
    DOFs at 0): static_load.payload_range there."""
    return payload_range(plant, current_limit, [0.0, 0.0, z, 0.0, 0.0])


def time_to_rest(z0, accel_least, accel_most, dt=1e-5, t_max=1.0):
    """Seconds of the fastest move from z0 > 0 at rest to 0 at rest, where at
    height z the acceleration can be anything in [accel_least(z), accel_most(z)]
    (m/s^2, up positive); None when the carrier cannot be brought to rest at 0.
    The braking curve is integrated backwards from (0, 0) under accel_most (z rises
    along it while v < 0; where v would reach 0 first there is no move), the fall
    forwards from (z0, 0) under accel_least until it crosses that curve."""
    z, v, t = 0.0, 0.0, 0.0
    curve = [(0.0, 0.0, 0.0)]                     # (z, v, time left to rest) along the braking curve
    while z < z0:
        a = accel_most(z)
        if a <= 0.0 and v >= 0.0:
            return None                           # no net upward force left to brake with
        v -= a * dt                               # backwards in time
        z -= v * dt
        t += dt
        curve.append((z, v, t))
        if t > t_max:
            return None
    zc, vc, tc = (np.array(c) for c in zip(*curve))
    z, v, t = z0, 0.0, 0.0
    while t <= t_max and z >= 0.0:
        if v <= np.interp(z, zc, vc):
            return t + float(np.interp(z, zc, tc))
        v += accel_least(z) * dt
        z += v * dt
        t += dt
    return None


def fastest_vertical_move(plant, current_limit, payload_kg, z0, n_heights=41):
    """time_to_rest for this plant from Z = z0 (m) with this payload, the force range
    at each height interpolated from n_heights solves between a little below 0 and
    z0; None where no move exists (or the model does not hold)."""
    carrier_kg = derive(dict(plant, payload_mass=0.0))["mass"][0]
    zs = np.linspace(-0.25 * z0, z0, n_heights)
    ranges = np.array([vertical_payload_range(plant, current_limit, z) for z in zs])
    if np.any(ranges[:, 0] > ranges[:, 1]):
        return None                  # somewhere the coils cannot even hold the other DOFs still

    def accel(column):
        return lambda z: ((carrier_kg + np.interp(z, zs, ranges[:, column])) / (carrier_kg + payload_kg) - 1.0) \
            * GRAVITY
    return time_to_rest(z0, accel(0), accel(1))
