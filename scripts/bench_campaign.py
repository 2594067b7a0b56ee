"""Campaign throughput and what feeds it, side by side in one run on this machine.

    python scripts/bench_campaign.py [--runs 400] [--seconds 0.5] [--workers 2]

Prints:
  process start to first simulated sample, warm cache (median of 5 fresh processes)
  per-core speed of the loop alone (x real time, 20 kHz) at the default plant
    fidelity and at the others side by side, each with the largest pose difference
    from a 4-substep RK4 reference over the Table II transient (0.5 mm in X)
  the same runs back to back in one process, then as a campaign on an embedded
    LocalCluster of --workers processes: throughput ratio, and the campaign's wall
    time against the ideal (simulated time / per-core speed / workers)
  what this machine gives in parallel beside them: plain processes (no Dask) running
    the same runs, and the loop alone on every core at once; how much of the
    campaign's wall time its workers spent inside runs, and a run's time in a worker
    against its time in one process
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
import hal  # noqa: E402,F401  (before numpy: one BLAS thread, as in maglevd's own commands)
import numpy as np  # noqa: E402
import yaml  # noqa: E402

START = ("import sys\n"
         "from maglevd.config.loader import load\n"
         "from maglevd.campaign.run_one import simulate\n"
         "c = load('configs/default.yaml')\n"
         "simulate(c, 1 / c['loop']['rate_hz'])\n"
         "sys.stdout.write('first sample\\n'); sys.stdout.flush()\n")


def _one_start():
    """Seconds from spawning the interpreter to its line after the first sample, and
    to its exit (the interpreter's teardown is not start-up, but is shown)."""
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-c", START], cwd=REPO, stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    t_first = time.perf_counter() - t0
    p.communicate()
    if p.returncode != 0 or line != "first sample\n":
        raise SystemExit(f"bench_campaign: the start-up probe failed (exit {p.returncode})")
    return t_first, time.perf_counter() - t0


def start_to_first_sample():
    _one_start()                                 # warm the cache
    times = [_one_start() for _ in range(5)]
    return statistics.median(t for t, _ in times), statistics.median(t for _, t in times)


def at_once(script, argvs):
    """Run `script` in one process per argv (a list of arguments each), released
    together once every one is compiled (from the cache) and waiting; returns
    what each printed, as floats."""
    procs = [subprocess.Popen([sys.executable, "-c", script, *argv], cwd=REPO, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for argv in argvs]
    for p in procs:
        p.stdout.readline()                      # 'ready'
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    return [float(p.communicate()[0]) for p in procs]


PLAIN = ("import sys, time\n"
         "from maglevd.campaign.run_one import run_config\n"
         "from maglevd.campaign.spec import load_campaign\n"
         "runs = load_campaign(sys.argv[1]).runs[int(sys.argv[2])::int(sys.argv[3])]\n"
         "run_config(runs[0].config, 0.01)\n"
         "sys.stdout.write('ready\\n'); sys.stdout.flush(); sys.stdin.readline()\n"
         "t0 = time.perf_counter()\n"
         "for r in runs:\n"
         "    run_config(r.config, float(sys.argv[4]))\n"
         "print(time.perf_counter() - t0)\n")


def plain_processes(spec, workers, seconds):
    """Wall time of `workers` plain processes (no Dask) running their share of the
    runs at once, from a common start: the most this machine gives in parallel."""
    return max(at_once(PLAIN, [[spec, str(k), str(workers), str(seconds)] for k in range(workers)]))


LOOP_EVERY_CORE = ("import sys, time, statistics\n"
                   "from maglevd.config.loader import load\n"
                   "from maglevd.campaign.run_one import simulate_figure_columns\n"
                   "c = load('configs/default.yaml', ['plant.initial.X=5.0e-4'])\n"
                   "simulate_figure_columns(c, 0.05, reuse=True)\n"
                   "sys.stdout.write('ready\\n'); sys.stdout.flush(); sys.stdin.readline()\n"
                   "w = []\n"
                   "for _ in range(3):\n"
                   "    t0 = time.perf_counter(); simulate_figure_columns(c, 1.0, reuse=True)\n"
                   "    w.append(time.perf_counter() - t0)\n"
                   "print(1 / statistics.median(w))\n")


def loop_on_every_core(workers):
    """The loop alone (x real time, median of 3 s a process) in `workers` processes
    at once: the per-core speed this machine gives when every core computes, which
    the loop alone on one core with the others idle overstates (shared L3, memory,
    the host)."""
    return statistics.mean(at_once(LOOP_EVERY_CORE, [[] for _ in range(workers)]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--seconds", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the back-to-back / plain / campaign comparison")
    ap.add_argument("--batch", type=int, help="runs per task (default: the campaign's own choice)")
    a = ap.parse_args()
    from maglevd.campaign.results import ResultStore
    from maglevd.campaign.run_one import run_config, simulate, simulate_figure_columns
    from maglevd.campaign.runner import (WarmUp, close_client, open_client, register_warm_up, run_campaign,
                                         warm_configs)
    from maglevd.campaign.spec import load_campaign
    from maglevd.config.loader import apply_override, load

    start_s = start_to_first_sample()
    # fidelities side by side: (label, overrides); the first is the default config's
    fidelities = [("default: substeps 1, magnetics per_step", []),
                  ("substeps 1, magnetics per_stage", ["sim.substeps=1", "sim.magnetics=per_stage"]),
                  ("substeps 2, magnetics per_stage (round one)", ["sim.substeps=2", "sim.magnetics=per_stage"])]
    configs = [load(os.path.join(REPO, "configs", "default.yaml"), ["plant.initial.X=5.0e-4"] + o) for _, o in fidelities]
    for c in configs:
        simulate(c, 0.01)
    walls = [[] for _ in configs]
    for _ in range(7):                     # interleaved, so host noise falls on every fidelity alike
        for k, c in enumerate(configs):
            t0 = time.perf_counter()
            simulate(c, 1.0, reuse=True)        # the loop alone: the output rows already paged in
            walls[k].append(time.perf_counter() - t0)
    speed = {label: 1.0 / statistics.median(w) for (label, _), w in zip(fidelities, walls)}

    def true_pose(overrides):
        cfg = load(os.path.join(REPO, "configs", "default.yaml"), ["plant.initial.X=5.0e-4"] + overrides)
        apply_override(cfg, "sim.seed", 0, "bench")
        rows, loop = simulate(cfg, 0.2)
        return rows[:, loop.layout.aux][:, :5]          # /sim/truth: the true pose
    reference = true_pose(["sim.substeps=4", "sim.magnetics=per_stage"])
    accuracy = {label: np.max(np.abs(true_pose(o) - reference), axis=0) for label, o in fidelities}

    with tempfile.TemporaryDirectory() as d:
        spec = os.path.join(d, "spec.yaml")
        with open(spec, "w") as f:
            yaml.safe_dump({"base": os.path.join(REPO, "configs", "default.yaml"), "set": ["plant.initial.X=5.0e-4"],
                            "duration_s": a.seconds, "seed": 1,
                            "design": {"random": {"n": a.runs, "sampler": "lhs", "keys": {
                                "plant.magnet_br": {"relative": 0.05}, "plant.payload_mass": {"uniform": [0, 0.1]}}}}},
                           f)
        camp = load_campaign(spec)
        client, what = open_client(None, a.workers)
        client.wait_for_workers(a.workers)
        # the workers warmed up first, as the back-to-back process already is
        t0 = time.perf_counter()
        register_warm_up(client, WarmUp(warm_configs(camp.runs)))
        warm_s = time.perf_counter() - t0
        # the same work three ways, in --rounds rounds, so a host slower for a minute
        # falls on all of them: one process back to back, plain processes, the campaign;
        # and the loop's own speed beside them (the ideal the campaign is held to)
        serial, plain, campaign, loop_speed, chunk_speed, first = [], [], [], [], [], []
        every_core, inside, run_ratio = [], [], []
        for k in range(a.rounds):
            t0 = time.perf_counter()
            for r in camp.runs:
                run_config(r.config, a.seconds)
            serial.append(time.perf_counter() - t0)
            plain.append(plain_processes(spec, a.workers, a.seconds))
            store = ResultStore(os.path.join(d, f"out{k}"), camp)
            t0 = time.perf_counter()
            run_campaign(camp, store, client, batch_size=a.batch,
                         on_rows=lambda done, failed: first.append(time.perf_counter() - t0) if done and len(first) == k else None)
            campaign.append(time.perf_counter() - t0)
            rows = store.rows()
            n_rows = len(rows)
            # where the campaign's wall time went: inside the runs (their own wall_s, per worker)
            # or around them (Dask, the client); and the median run in a worker against the mean one back to back
            inside.append(sum(r["wall_s"] for r in rows) / a.workers / campaign[-1])
            run_ratio.append(statistics.median(r["wall_s"] for r in rows) / (serial[-1] / len(camp.runs)))
            every_core.append(loop_on_every_core(a.workers))
            # the loop alone two ways: into whole rows (maglevd sim) and in the campaign's chunks;
            # the ideal takes the faster
            w, wc = [], []
            for _ in range(3):
                t0 = time.perf_counter()
                simulate(configs[0], 1.0, reuse=True)
                w.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                simulate_figure_columns(configs[0], 1.0, reuse=True)
                wc.append(time.perf_counter() - t0)
            loop_speed.append(1.0 / statistics.median(w))
            chunk_speed.append(1.0 / statistics.median(wc))
        close_client(client)
    serial_s, plain_s, campaign_s = (statistics.median(x) for x in (serial, plain, campaign))
    throughput = statistics.median(s_ / c_ for s_, c_ in zip(serial, campaign))
    per_core = max(statistics.median(loop_speed), statistics.median(chunk_speed))
    sim_total = a.runs * a.seconds
    ideal = sim_total / per_core / a.workers
    ideal_runs = serial_s / a.workers            # the same runs' own per-core speed
    print(f"process start to first simulated sample, warm cache: {start_s[0]:.2f} s (median of 5; target <= 1 s); "
          f"to the process's exit {start_s[1]:.2f} s")
    names = ("X m", "theta rad", "Z m", "phi rad", "psi rad")
    print("per-core speed, loop alone, 20 kHz, adaptive controller (median of 7, interleaved; target >= 30x), and the "
          "max |pose - 4-substep per-stage RK4| over 0.2 s of the Table II transient:")
    for label, v in speed.items():
        print(f"  {label:45s} {v:5.1f}x real time;  "
              + ", ".join(f"{n.split()[0]} {e:.1e} {n.split()[1]}" for n, e in zip(names, accuracy[label])))
    print(f"{a.runs} runs x {a.seconds} s ({sim_total:.0f} s simulated):")
    print(f"  (medians of {a.rounds} rounds, each: one process, plain processes, the campaign, the loop alone)")
    print(f"  one process, back to back: {serial_s:6.1f} s  ({a.runs / serial_s:.1f} runs/s); rounds "
          + ", ".join(f"{x:.2f}" for x in serial))
    print(f"  the loop alone beside them: {statistics.median(loop_speed):.1f}x real time per core into whole rows, "
          f"{statistics.median(chunk_speed):.1f}x in the campaign's chunks (the ideal takes {per_core:.1f}x); rounds "
          + ", ".join(f"{x:.1f}/{y:.1f}" for x, y in zip(loop_speed, chunk_speed)))
    print(f"  campaign, {what}: {campaign_s:6.1f} s  ({n_rows / campaign_s:.1f} runs/s), "
          f"throughput {throughput:.2f}x one process (target >= 1.8x; rounds "
          + ", ".join(f"{s_ / c_:.2f}" for s_, c_ in zip(serial, campaign)) + "); "
          f"wall {100 * (campaign_s / ideal - 1):+.1f} % against the ideal {ideal:.2f} s from the loop's speed "
          f"(target within 15 %; rounds " + ", ".join(f"{100 * (c_ * per_core * a.workers / sim_total - 1):+.0f}" for c_ in campaign)
          + f" %), {100 * (campaign_s / ideal_runs - 1):+.0f} % against {ideal_runs:.2f} s from the runs' own back to back; "
          f"--batch {a.batch or 'guided'}; first rows after {statistics.median(first) if first else float('nan'):.2f} s")
    print(f"  {a.workers} plain processes at once, no Dask, each its share back to back: {plain_s:6.2f} s, "
          f"{serial_s / plain_s:.2f}x one process: what this machine gives in parallel; the campaign reaches "
          f"{100 * plain_s / campaign_s:.0f} % of it; plain against the ideal {100 * (plain_s / ideal - 1):+.0f} %")
    per_core_all = statistics.median(every_core)
    ideal_all = sim_total / per_core_all / a.workers
    print(f"  the loop alone on all {a.workers} cores at once: {per_core_all:.1f}x real time per core "
          f"({100 * (per_core_all / per_core - 1):+.0f} % against one core with the others idle; rounds "
          + ", ".join(f"{x:.1f}" for x in every_core) + f"); the campaign against that ideal "
          f"{ideal_all:.2f} s: {100 * (campaign_s / ideal_all - 1):+.1f} %")
    print(f"  the campaign's wall time inside the runs (their wall_s per worker): {100 * statistics.median(inside):.0f} %"
          f" (rounds " + ", ".join(f"{100 * x:.0f}" for x in inside) + "); the median run in a worker takes "
          f"{statistics.median(run_ratio):.2f}x the mean run back to back in one process (rounds "
          + ", ".join(f"{x:.2f}" for x in run_ratio) + ")")
    print(f"  the workers' warm-up before the first round (kernels from the cache): {warm_s:.1f} s")

if __name__ == "__main__":
    main()
