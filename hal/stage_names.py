"""Names of the stage, shared by the controller side and the simulator.

The pose / DOF order used everywhere in maglevd is paper 000 §IV-A's x1..x5;
the coils are paper 000 §II-B's channels (IA drives magnets A and B in
series); the gap sensors are paper 001 eq. 11-13's h1..h5.  Both the
controllers (maglevd/) and the physics (sim_plant/) import these from here,
so neither depends on the other.
"""
X, THETA, Z, PHI, PSI = 0, 1, 2, 3, 4
DOF_NAMES = ("X", "theta", "Z", "phi", "psi")
ANGULAR_DOFS = ("theta", "phi", "psi")          # rad; the others are m
N_DOF = 5

I1, I2, IA, IC, ID = 0, 1, 2, 3, 4
COIL_NAMES = ("I1", "I2", "IA", "IC", "ID")
N_COIL = 5

SENSOR_NAMES = ("h1", "h2", "h3", "h4", "h5")
N_SENSOR = 5


def dof_unit(name):
    """'rad' for the angular DOFs, 'm' for X and Z."""
    return "rad" if name in ANGULAR_DOFS else "m"
