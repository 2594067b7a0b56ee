"""Benchmark of the simulated stage at 20 kHz (issue: simulated stage).

Prints, side by side in one run, medians of repeated measurements:
  us per plant step (one RK4 step), us per full sample (card read + write +
  plant + cycle), and the speed factor (simulated s per wall s) of the lockstep
  loop without logging and of `maglevd sim` with every sample logged to MCAP.

    python scripts/bench_sim.py [--seconds 2] [--repeats 5]
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from numba import njit  # noqa: E402

from hal.backends import make_card  # noqa: E402
from maglevd.config.loader import defaults  # noqa: E402
from maglevd.rt.wiring import make_loop  # noqa: E402
from maglevd.tools.offline_sim import run_sim  # noqa: E402
from sim_plant.integrator import rk4_step  # noqa: E402


def _config(substeps):
    c = defaults()
    c["loop"]["rate_hz"] = 20000.0
    c["sim"]["substeps"] = substeps
    c["plant"]["initial"]["X"] = 1e-5
    return c


def plant_step_us(substeps, n=20000):
    card = make_card(_config(substeps))
    card.open()
    x, p, clock, events, cursor, rng, work, q = card.stage
    amp = np.zeros(5)
    h = clock[1]
    @njit
    def many(x, p, h, amp, work, q, n):
        for k in range(n):
            rk4_step(x, p, k * h, h, amp, work, q, False)

    many(x, p, h, amp, work, q, 10)
    t0 = time.perf_counter()
    many(x, p, h, amp, work, q, n)
    return (time.perf_counter() - t0) / n * 1e6


def loop_speed(substeps, seconds):
    config = _config(substeps)
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    rows = np.zeros((2000, loop.layout.width))
    args = (card.device, loop.io, loop.ctrl, loop.safety, loop.buf, loop.rate_hz)
    run_lockstep = loop.entry.run_lockstep
    run_lockstep(*args, 0, rows[:10])                    # compile (or load from the cache)
    n_blocks = int(seconds * loop.rate_hz / rows.shape[0])
    t0 = time.perf_counter()
    for b in range(n_blocks):
        run_lockstep(*args, 10 + b * rows.shape[0], rows)
    wall = time.perf_counter() - t0
    n = n_blocks * rows.shape[0]
    return wall / n * 1e6, n / loop.rate_hz / wall


def logged_speed(substeps, seconds):
    config = _config(substeps)
    with tempfile.TemporaryDirectory() as d:
        run_sim(config, 0.01, os.path.join(d, "warm.mcap"), progress=False)     # compile outside the timing
        r = run_sim(config, seconds, os.path.join(d, "run.mcap"), progress=False)
        size = os.path.getsize(os.path.join(d, "run.mcap"))
    return r.sim_seconds / r.wall_seconds, size / r.sim_seconds / 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repetition")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--substeps", type=int, nargs="*", default=[1, 2, 4])
    a = ap.parse_args()
    print(f"20 kHz loop, controller none, {a.seconds} s simulated, median of {a.repeats}")
    print(f"{'substeps':>8} {'us/plant step':>14} {'us/sample':>10} {'x real time':>12} "
          f"{'x real time logged':>19} {'MB per sim s':>13}")
    for s in a.substeps:
        step = statistics.median(plant_step_us(s) for _ in range(a.repeats))
        loop = [loop_speed(s, a.seconds) for _ in range(a.repeats)]
        logged = [logged_speed(s, a.seconds) for _ in range(a.repeats)]
        print(f"{s:>8} {step:>14.3f} {statistics.median(u for u, _ in loop):>10.3f} "
              f"{statistics.median(x for _, x in loop):>12.1f} {statistics.median(x for x, _ in logged):>19.1f} "
              f"{statistics.median(m for _, m in logged):>13.2f}")


if __name__ == "__main__":
    main()
