"""Numerical linearisation of the stage about an operating point.

Used to check the plant against the papers' qualitative facts: X and theta
laterally unstable (a positive real eigenvalue), Z, phi, psi vertically stable
and lightly damped (paper 000 §II-C, paper 001 §2).
"""
import numpy as np

from sim_plant import layout as L
from sim_plant.dynamics import derivative
from sim_plant.dynamics import N_FORCE_ROWS

N_LIN = L.SENS       # pose, rates and coil currents; the sensor states do not feed back


def jacobian(x0, p, t=0.0, rel_step=1e-7):
    """Central-difference Jacobian of dx/dt over states 0..N_LIN with the coils' inputs at zero."""
    amp = np.zeros(L.N_COIL)
    q = np.zeros((N_FORCE_ROWS, 5))
    a = np.zeros((N_LIN, N_LIN))
    fp, fm = np.zeros(L.N_STATE), np.zeros(L.N_STATE)
    scale = np.concatenate([np.full(5, 1e-3), np.full(5, 1e-2), np.full(5, 1e-1)])
    for j in range(N_LIN):
        dx = rel_step * 1e3 * scale[j]
        xp, xm = x0.copy(), x0.copy()
        xp[j] += dx
        xm[j] -= dx
        derivative(xp, p, t, amp, fp, q)
        derivative(xm, p, t, amp, fm, q)
        a[:, j] = (fp[:N_LIN] - fm[:N_LIN]) / (2 * dx)
    return a


def dof_eigenvalues(a):
    """For each DOF, the eigenvalues whose eigenvector is dominated by that DOF's
    displacement, as {name: array of complex}."""
    w, v = np.linalg.eig(a)
    out = {n: [] for n in L.DOF_NAMES}
    for k in range(len(w)):
        vec = np.abs(v[:5, k]) * np.array([1, 0.06, 1, 0.07, 0.06])   # rad -> m at the magnets
        if np.abs(v[5:10, k]).max() + vec.max() < 1e-9 * np.abs(v[:, k]).max():
            continue
        if vec.max() < 0.2 * np.abs(v[L.CUR:, k]).max() * 1e-3:
            continue              # an electrical (coil) mode
        out[L.DOF_NAMES[int(np.argmax(vec))]].append(w[k])
    return {n: np.array(vals) for n, vals in out.items()}


def equilibrium(x_guess, p, iters=30):
    """Pose at rest with the coils off (Newton on the rate equations)."""
    x = x_guess.copy()
    amp = np.zeros(L.N_COIL)
    q, f = np.zeros((N_FORCE_ROWS, 5)), np.zeros(L.N_STATE)
    for _ in range(iters):
        derivative(x, p, 0.0, amp, f, q)
        a = jacobian(x, p)
        j = a[5:10, 0:5]
        step = np.linalg.solve(j, -f[5:10])
        x[:5] += step
        if np.abs(step).max() < 1e-13:
            break
    return x
