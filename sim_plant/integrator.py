"""Classical fourth-order Runge-Kutta step over the stage dynamics."""
from sim_plant.dynamics import magnetic_forces, rates
from sim_plant.layout import N_STATE
from sim_plant.plant_jit import plant_jit

# rows of the work array
K1, K2, K3, K4, XT = 0, 1, 2, 3, 4
N_WORK = 5
TINY = 1e-200


@plant_jit
def rk4_step(x, p, t, h, amp_in, work, q, frozen_magnetics):
    """Advance x by one step h with the amplifier inputs held (zero-order hold).
    work is float64[5, N_STATE] scratch, q float64[N_FORCE_ROWS, 5].
    frozen_magnetics: the magnetic forces (pose-only, the costly part) are
    evaluated once at the step's start and held over its four stages; every
    other term (currents, velocities, stops, damping, sensors) is RK4 as usual."""
    k1, k2, k3, k4, xt = work[K1], work[K2], work[K3], work[K4], work[XT]
    magnetic_forces(x, p, q)
    rates(x, p, t, amp_in, k1, q)
    for i in range(N_STATE):
        xt[i] = x[i] + 0.5 * h * k1[i]
    if not frozen_magnetics:
        magnetic_forces(xt, p, q)
    rates(xt, p, t + 0.5 * h, amp_in, k2, q)
    for i in range(N_STATE):
        xt[i] = x[i] + 0.5 * h * k2[i]
    if not frozen_magnetics:
        magnetic_forces(xt, p, q)
    rates(xt, p, t + 0.5 * h, amp_in, k3, q)
    for i in range(N_STATE):
        xt[i] = x[i] + h * k3[i]
    if not frozen_magnetics:
        magnetic_forces(xt, p, q)
    rates(xt, p, t + h, amp_in, k4, q)
    c = h / 6.0
    for i in range(N_STATE):
        v = x[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        # flush to zero: a decaying state must not reach the denormal range,
        # where every floating-point operation costs ~100x (a timing hazard)
        x[i] = v if abs(v) > TINY else 0.0
