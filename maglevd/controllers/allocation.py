"""Current allocation: modal command u -> coil currents within each coil's limit.

Unconstrained, I = T^-1 u (paper 000 eq. 3.1-3.2 inverted).  The map is square
(five coils, five modes), so when a coil reaches its limit some DOF has to
give.  Clipping that coil alone would shift every mode it serves at once: IA
serves Z, phi and psi.  Instead each block -- lateral (I1, I2 <- u1 X,
u2 theta), vertical (IA, IC, ID <- u3 Z, u4 phi, u5 psi) -- is a small
weighted least-squares problem.  A coil past its limit is fixed there, the
worst first, and the block's other coils are solved again to deliver as
much of the command as they can, in the priority of `allocation.weights`
(by default X before theta, and Z, phi, psi alike: with Z first, psi was
the mode given up in a heavy transient, docs/controllers.md "Headroom"), until none
is past its limit (an active set, at most one pass per coil).  The modal
command achieved, u_ach = T I, is what the controllers' anti-windup compares
their command with.
"""
from hal.kernel_jit import kernel_jit
from maglevd.rt.kinematics import modal_from_currents

# u = T I (maglevd.rt.kinematics.modal_from_currents), per block: rows modes, columns coils
LATERAL_T = ((1.0, 1.0), (-1.0, 1.0))                               # u1, u2 <- I1, I2
VERTICAL_T = ((2.0, 1.0, 1.0), (0.0, 1.0, -1.0), (2.0, -1.0, -1.0))  # u3, u4, u5 <- IA, IC, ID


@kernel_jit
def _t(block, m, c):
    return LATERAL_T[m][c] if block == 0 else VERTICAL_T[m][c]


@kernel_jit
def modal_component(currents, d):
    """u_d = (T I)_d: the modal command the currents deliver on DOF d (a row of
    the block tables, so the anti-windup sees exactly what the allocation solved)."""
    block, m, first, n = (0, d, 0, 2) if d < 2 else (1, d - 2, 2, 3)
    u = 0.0
    for c in range(n):
        u += _t(block, m, c) * currents[first + c]
    return u


def _check_tables():
    """The block tables are maglevd.rt.kinematics' T, column by column."""
    import numpy as np
    for coil in range(5):
        i, u = np.zeros(5), np.zeros(5)
        i[coil] = 1.0
        getattr(modal_from_currents, "py_func", modal_from_currents)(i, u)     # plain under NUMBA_DISABLE_JIT
        block, c, modes = (LATERAL_T, coil, range(2)) if coil < 2 else (VERTICAL_T, coil - 2, range(2, 5))
        if any(u[d] != block[d - modes[0]][c] for d in modes) or any(u[d] != 0.0 for d in range(5) if d not in modes):
            raise ImportError("maglevd.controllers.allocation: the block tables differ from kinematics' T")


@kernel_jit
def _solve_block(block, u, w, currents, fixed, first_mode, first_coil, n):
    """Weighted least squares for the block's free coils, the fixed ones (bit c of
    the mask `fixed` for coil c) held."""
    free_a, free_b, n_free = -1, -1, 0
    for c in range(n):
        if not (fixed >> (first_coil + c)) & 1:
            if n_free == 0:
                free_a = c
            else:
                free_b = c
            n_free += 1
    if n_free == 0 or n_free == n:
        return
    # residual command once the fixed coils' share is taken out
    maa = mab = mbb = ra = rb = 0.0
    for m in range(n):
        r = u[first_mode + m]
        for c in range(n):
            if (fixed >> (first_coil + c)) & 1:
                r -= _t(block, m, c) * currents[first_coil + c]
        wm = w[first_mode + m]
        ta = _t(block, m, free_a)
        maa += wm * ta * ta
        ra += wm * ta * r
        if n_free == 2:
            tb = _t(block, m, free_b)
            mab += wm * ta * tb
            mbb += wm * tb * tb
            rb += wm * tb * r
    if n_free == 1:
        currents[first_coil + free_a] = ra / maa
    else:
        det = maa * mbb - mab * mab
        currents[first_coil + free_a] = (mbb * ra - mab * rb) / det
        currents[first_coil + free_b] = (maa * rb - mab * ra) / det


@kernel_jit
def allocate(u, i_max, weights, currents):
    """Coil currents for modal command u (5) within +-i_max (5), in place into
    currents (5), which holds T^-1 u on entry.  Returns the number of coils held
    at their limit."""
    n_fixed = 0
    fixed = 0                                   # bit c: coil c held at its limit
    for block in range(2):
        first_coil, first_mode, n = (0, 0, 2) if block == 0 else (2, 2, 3)
        for _ in range(n):
            worst, excess = -1, 0.0
            for c in range(first_coil, first_coil + n):
                if not (fixed >> c) & 1:
                    e = abs(currents[c]) - i_max[c]
                    if e > excess:
                        worst, excess = c, e
            if worst < 0:
                break
            currents[worst] = i_max[worst] if currents[worst] > 0.0 else -i_max[worst]
            fixed |= 1 << worst
            n_fixed += 1
            _solve_block(block, u, weights, currents, fixed, first_mode, first_coil, n)
    return n_fixed


_check_tables()
