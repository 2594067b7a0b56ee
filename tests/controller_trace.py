"""Run each controller kernel on a fixed input sequence and save what it commands.

Used by tests/test_controllers.py twice: compiled, and with NUMBA_DISABLE_JIT=1
(every kernel as plain Python), to show both give the same numbers.
    python tests/controller_trace.py OUT.npz
"""
import sys

import numpy as np

from maglevd.config.loader import defaults
from maglevd.controllers import adaptive, pid_kinematic, pid_naive
from maglevd.controllers.registry import make_arrays


def trace(module, config, n=400):
    gains, state = make_arrays(config, module)
    rng = np.random.default_rng(3)
    volts = np.zeros(5)
    out = np.zeros((n, 5 + state.shape[0]))
    for k in range(n):
        t = k * gains[0]
        pose = np.array([4e-4, 3e-3, -2e-4, 1e-3, -2e-3]) * np.exp(-t * 30) + rng.normal(0, 1e-6, 5)
        currents = rng.normal(0, 0.05, 5)
        module.step(t, pose, currents, gains, state, volts)
        out[k, :5] = volts
        out[k, 5:] = state
    return out


def main(path):
    config = defaults()
    config["controller"]["excitation"].update(dof="Z", amplitude=1e-5)
    result = {m.__name__.rsplit(".", 1)[-1]: trace(m, config) for m in (adaptive, pid_kinematic, pid_naive)}
    config["controller"]["adaptive"]["estimated_pose"] = True          # the law on the observer's pose
    result["adaptive_estimated_pose"] = trace(adaptive, config)
    np.savez(path, **result)


if __name__ == "__main__":
    main(sys.argv[1])
