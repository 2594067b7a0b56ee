"""Wire-dipole magnetics of paper 000 §II-A, evaluated at the displaced magnet.

Every coil and every rubber magnet is reduced (Assumptions A-C) to infinitely
long straight wires along Y; every NdFeB magnet (Assumption D) to one dipole u.
A wire carrying current I, seen from an offset (dx, dz), makes the field of
eq. 2.5:  B = mu0 I / (2 pi) * (-dz, 0, dx) / (dx^2 + dz^2).
The force on the dipole is F = grad(u . B) (eq. 2.6-2.8) and the torque
T = u x B (eq. 2.9).  With u = (0, 0, u_z) these reduce to eq. 2.10-2.12;
here u may be tilted by the carrier's roll and pitch, so its x and y parts
are kept.  Nothing is linearised: this is what replaces eq. 2.18-2.21.
"""
from sim_plant.plant_jit import plant_jit

MU0 = 4e-7 * 3.141592653589793
MU0_OVER_2PI = 2e-7


@plant_jit
def wire_wrench(dx, dz, ux, uy, uz):
    """Force (fx, fz) and torque (tx, ty, tz) on dipole (ux, uy, uz) at offset
    (dx, dz) from a wire along Y, per unit of mu0*I/(2 pi) (eq. 2.5, 2.9-2.12)."""
    inv_r2 = 1.0 / (dx * dx + dz * dz)
    inv_r4 = inv_r2 * inv_r2
    bx = -dz * inv_r2
    bz = dx * inv_r2
    dbx_dx = 2.0 * dx * dz * inv_r4              # = -dBz/dz (div B = 0)
    dbx_dz = (dz * dz - dx * dx) * inv_r4        # = dBz/dx  (curl B = 0)
    fx = ux * dbx_dx + uz * dbx_dz               # eq. 2.10 when ux = 0
    fz = ux * dbx_dz - uz * dbx_dx               # eq. 2.11 when ux = 0
    tx = uy * bz
    ty = uz * bx - ux * bz                       # eq. 2.12 when ux = 0
    tz = -uy * bx
    return fx, fz, tx, ty, tz


@plant_jit
def wire_pair_wrench(xr, zr, ux, uy, uz, xw, zw, sign_left):
    """Wrench on a dipole at track-relative (xr, zr) from two wires at (+xw, zw)
    (current +1) and (-xw, zw) (current sign_left), per unit mu0*I/(2 pi).

    sign_left = -1 is an oblong coil (levitator, rubber magnet: a loop around
    the slot); sign_left = +1 two bundles carrying the same way (stabilizer)."""
    fx1, fz1, tx1, ty1, tz1 = wire_wrench(xr - xw, zr - zw, ux, uy, uz)
    fx2, fz2, tx2, ty2, tz2 = wire_wrench(xr + xw, zr - zw, ux, uy, uz)
    s = sign_left
    return (fx1 + s * fx2, fz1 + s * fz2, tx1 + s * tx2, ty1 + s * ty2,
            tz1 + s * tz2)
