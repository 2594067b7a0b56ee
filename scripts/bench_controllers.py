"""Cost of one controller step (reference, rates, law, transforms, current loops).

Each kernel runs 200 000 times inside one compiled loop on a slowly varying
noisy pose; prints the median us per step of 7 repetitions, side by side.

    python scripts/bench_controllers.py
"""
import os
import statistics
import sys
import time

import numpy as np
from numba import njit

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from maglevd.config.loader import defaults  # noqa: E402
from maglevd.controllers import adaptive, pid_kinematic, pid_naive, zero_current  # noqa: E402
from maglevd.controllers.registry import make_arrays  # noqa: E402


@njit
def _many(step, poses, currents, gains, state, volts, dt):
    for k in range(poses.shape[0]):
        step(k * dt, poses[k], currents[k], gains, state, volts)
    return volts[0]


def main():
    config = defaults()
    n = 200_000
    rng = np.random.default_rng(0)
    poses = 1e-4 * np.sin(np.arange(n)[:, None] * 1e-3 + np.arange(5)) + rng.normal(0, 5e-7, (n, 5))
    currents = rng.normal(0, 0.01, (n, 5))
    print(f"{'controller':16s} {'us/step (median of 7)':>22s}")
    for name, module in (("none", zero_current), ("pid kinematic", pid_kinematic), ("pid naive", pid_naive),
                         ("adaptive", adaptive)):
        gains, state = make_arrays(config, module)
        volts = np.zeros(5)
        _many(module.step, poses[:10], currents[:10], gains, state, volts, gains[0])
        times = []
        for _ in range(7):
            t0 = time.perf_counter()
            _many(module.step, poses, currents, gains, state, volts, gains[0])
            times.append((time.perf_counter() - t0) / n * 1e6)
        print(f"{name:16s} {statistics.median(times):22.3f}")


if __name__ == "__main__":
    main()
