"""Benchmark of the real-time daemon at 20 kHz (issue: the real-time daemon).

In one run, one after the other on this machine:
  1. cyclictest (Debian rt-tests) at the same period, priority and CPU, for
     the same time: the machine's own wake-up latency;
  2. `maglevd run` on the simulated stage (wall clock), with a telemetry
     subscriber measuring end-to-end latency; its per-sample wake-up lateness
     and execution time come from the log's /maglev/timing channel;
  3. the logger alone: the most samples per second SampleLog sustains with
     rows of the daemon's width.
Prints one table (us): p50 / p99 / p99.9 / max, overruns, dropped samples,
execution as % of the period, logger headroom.

    python scripts/bench_daemon.py [--seconds 60] [--rate 20000]
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import json
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cyclictest(seconds, period_us, cpu, prio):
    if not shutil.which("cyclictest"):
        return None
    out = subprocess.run(["cyclictest", "-m", "-q", "-t1", f"-p{prio}", f"-i{period_us}", f"-a{cpu}",
                          f"-D{int(seconds)}", "-h2000"], capture_output=True, text=True).stdout
    hist = np.zeros(2001, dtype=np.int64)
    for line in out.splitlines():
        m = re.match(r"^(\d{6})\s+(\d+)", line)
        if m:
            hist[int(m.group(1))] = int(m.group(2))
    mx = re.search(r"# Max Latencies:\s+(\d+)", out)
    over = re.search(r"# Histogram Overflows:\s+(\d+)", out)
    return hist, int(mx.group(1)) if mx else None, int(over.group(1)) if over else 0


def pct_hist(hist, qs=(50, 99, 99.9)):
    cdf = np.cumsum(hist)
    return [float(np.searchsorted(cdf, q / 100 * cdf[-1])) for q in qs]


SUBSCRIBER = r"""
import json, os, sys, time
import msgpack, zmq
endpoint, t0_ns, seconds, cpus, fifo = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], int(sys.argv[5])
if cpus:
    os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
if fifo:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))
sub = zmq.Context.instance().socket(zmq.SUB)
sub.setsockopt(zmq.SUBSCRIBE, b"maglev/sample")
sub.setsockopt(zmq.RCVTIMEO, 200)
sub.connect(endpoint)
lat, end = [], time.monotonic() + seconds
while time.monotonic() < end:
    try:
        _, payload = sub.recv_multipart()
    except zmq.Again:
        continue
    now = time.monotonic_ns()
    lat.append((now - (t0_ns + msgpack.unpackb(payload)["timestamp"] * 1e9)) / 1e3)
print(json.dumps(lat[100:]))
"""


def telemetry_latency(endpoint, t0_ns, seconds, cpus, fifo):
    """End-to-end latencies (us) seen by a subscriber process, pinned to `cpus` (or
    wherever the scheduler puts it: None), at SCHED_FIFO `fifo` (0: SCHED_OTHER)."""
    return subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint, str(t0_ns), str(seconds),
                             ",".join(map(str, cpus)) if cpus else "", str(fifo)], stdout=subprocess.PIPE, text=True)


def start_to_armed(cfg, env, control, log):
    """Seconds from `maglevd run` to the loop running, on a warm cache, and the
    daemon's own warm-up figure (its `config` event's warm_up_s)."""
    from maglevd.net.control_client import request
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", cfg, "--log", log],
                            env=env, stderr=subprocess.DEVNULL)
    while True:
        try:
            if request(control, {"cmd": "status"}, 0.2)["status"]["state"] == "running":
                break
        except Exception:
            if proc.poll() is not None:
                raise RuntimeError("the daemon exited during start") from None
            time.sleep(0.01)
    armed = time.monotonic() - t0
    request(control, {"cmd": "stop"}, 5.0)
    proc.wait(30)
    from tests.mcap_read import read_log
    import json
    warm = [json.loads(e["detail"]).get("warm_up_s") for e in read_log(log, "/maglev/event") if e["kind"] == "config"]
    return armed, warm[0] if warm else float("nan")


def logger_capacity(width, seconds=3.0):
    from hal.sim_card import SimCard
    from maglevd.config.loader import defaults
    from maglevd.log.sample_log import SampleLog
    from maglevd.rt.wiring import make_loop
    loop = make_loop(defaults(), None, live_switch=True)       # the daemon's row layout, with the sim card's aux
    layout = type(loop.layout)(10, 5, SimCard.aux_size(), loop.layout.ctrl.stop - loop.layout.ctrl.start)
    rng = np.random.default_rng(0)
    block = rng.normal(size=(2000, layout.width))
    block[:, layout.ctrl.start] = 1.0
    with tempfile.TemporaryDirectory() as d:
        log = SampleLog(os.path.join(d, "cap.mcap"), layout, loop.channels, 20000.0, SimCard, loop.logged, 0, True)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            rows = log.block()                  # the daemon's preallocated blocks
            rows[:] = block
            rows[:, 0] = (n + np.arange(2000)) / 20000.0
            rows[:, 1] = n + np.arange(2000)
            log.submit(rows)
            n += 2000
        log.close()
        return n / (time.perf_counter() - t0)


def q(x):
    return [float(np.percentile(x, 50)), float(np.percentile(x, 99)), float(np.percentile(x, 99.9)), float(x.max())]


def variant_yaml(variant):
    """'telemetry.packer=python,log.nice=0' -> YAML lines merged into the bench config."""
    sections = {}
    for item in filter(None, variant.split(",")):
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        sections.setdefault(section, []).append(f"{name}: {value}")
    return sections


def run_daemon(a, variant):
    """One daemon run with the config overrides of `variant` (see variant_yaml): loop
    lateness and execution (us), logged sequence numbers, telemetry end-to-end
    latencies (us), the final status, and the warm start figures."""
    from maglevd.net.control_client import request
    with tempfile.TemporaryDirectory() as d:
        port = 29000 + os.getpid() % 1000
        cfg = os.path.join(d, "bench.yaml")
        sections = {"loop": [f"rate_hz: {a.rate}"], "controller": [f"type: {a.controller}"],
                    "telemetry": [f"endpoint: 'tcp://127.0.0.1:{port}'"],
                    "daemon": ["fault_after_overruns: 1000000000"]}
        for section, lines in variant_yaml(variant).items():
            sections.setdefault(section, []).extend(lines)
        with open(cfg, "w") as f:
            f.write("".join(f"{k}: {{{', '.join(v)}}}\n" for k, v in sections.items()))
        env = dict(os.environ, MAGLEVD_RUNTIME_DIR=os.path.join(d, "run"), PYTHONPATH=REPO)
        log = os.path.join(d, "bench.mcap")
        control = f"ipc://{os.path.join(d, 'run', 'control.sock')}"
        starts = [start_to_armed(cfg, env, control, os.path.join(d, f"warm{k}.mcap")) for k in range(3)]
        proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", cfg, "--log", log,
                                 "--duration", str(a.seconds)], env=env, stderr=subprocess.PIPE, text=True)
        t0 = 0
        while not t0 and proc.poll() is None:
            try:
                t0 = request(control, {"cmd": "status"}, 0.5)["status"]["t0_monotonic_ns"]
            except Exception:
                time.sleep(0.2)
        # one subscriber process where the scheduler puts it (kept off the loop's CPU instead, as
        # isolcpus= would keep it, it measured the same: 467 vs 484 us p50 side by side)
        subs = [telemetry_latency(f"tcp://127.0.0.1:{port}", t0, a.seconds - 3, None, fifo)
                for fifo in sorted({0, a.subscriber_fifo})]
        final = None
        while proc.poll() is None:
            try:
                final = request(control, {"cmd": "status"}, 0.5)["status"]
            except Exception:
                pass
            time.sleep(0.5)
        lat = [np.array(json.loads(sub.communicate()[0] or "[]")) for sub in subs]
        err = proc.stderr.read()
        if proc.returncode != 0:
            print(err)
        from tests.mcap_read import read_log
        timing = read_log(log, "/maglev/timing")
        late = np.array([m.lateness_us for m in timing])
        exe = np.array([m.exec_us for m in timing])
        seq = np.array([m.seq for m in read_log(log, "/maglev/sample")])
    return late, exe, seq, lat, final, starts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=20000.0)
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--variants", nargs="+", default=["telemetry.packer=native",
                                                     "telemetry.packer=native,log.writer_nice=0,telemetry.io_priority=0",
                                                     "telemetry.packer=python"],
                    help="daemon runs side by side, each a comma-separated list of config key=value")
    ap.add_argument("--subscriber-fifo", type=int, default=0,
                    help="also run a second subscriber at this SCHED_FIFO priority beside the SCHED_OTHER one")
    a = ap.parse_args()
    from maglevd.daemon import rt_host
    period_us = int(round(1e6 / a.rate))
    cpu = os.cpu_count() - 1
    print(f"{a.rate:.0f} Hz ({period_us} us), {a.seconds:.0f} s each, CPU {cpu}, SCHED_FIFO 80; "
          f"RT throttling before the run: {rt_host.describe_throttling()}")
    rows = []
    saved = rt_host.disable_throttling()[1]     # the daemon does the same by default; same for both
    try:
        ct = cyclictest(a.seconds, period_us, cpu, 80)
    finally:
        rt_host.restore_throttling(saved)
    if ct:
        hist, mx, over = ct
        p = pct_hist(hist)
        rows.append(("cyclictest wake-up", p[0], p[1], p[2], mx, "", "", ""))
    starts, final, notes = None, None, []
    for k, variant in enumerate(a.variants, 1):
        packer = f"v{k}"
        notes.append(f"[{packer}] = {variant}")
        late, exe, seq, lat, final, st = run_daemon(a, variant)
        starts = starts or st
        expected = int(a.seconds * a.rate)
        overruns = final["overruns"] if final else "?"
        dropped = (final or {}).get("dropped_log", "?")
        lp, ep = q(late), q(exe)
        rows.append((f"[{packer}] wake-up lateness", *lp, f"{overruns}", f"{expected - len(seq)} of {expected}", ""))
        rows.append((f"[{packer}] execution", *ep, "", "", f"{100 * ep[1] / period_us:.1f} % (p99)"))
        for fifo, l in zip(sorted({0, a.subscriber_fifo}), lat):
            if len(l):
                who = f"FIFO {fifo} sub" if fifo else "telemetry e2e"
                rows.append((f"[{packer}] {who}", *q(l), "", f"{len(l)} received", ""))
        notes.append(f"[{packer}] logger dropped (the daemon's own count): {dropped}; "
                     f"telemetry: {(final or {}).get('realtime', {}).get('telemetry_packer')}")
    cap = logger_capacity(0)
    print(f"{'':26s} {'p50':>8s} {'p99':>8s} {'p99.9':>8s} {'max':>9s} {'overruns':>9s} {'missing samples':>18s} {'of period':>14s}")
    for name, p50, p99, p999, mx, o, dr, per in rows:
        print(f"{name:26s} {p50:8.1f} {p99:8.1f} {p999:8.1f} {mx if isinstance(mx, str) else float(mx):9.1f} "
              f"{o:>9s} {dr:>18s} {per:>14s}")
    print("\n".join(notes))
    print(f"logger capacity: {cap:,.0f} samples/s = {cap / a.rate:.1f}x the loop rate "
          f"(every channel of the daemon's log, zstd)")
    print(f"realtime features: {(final or {}).get('realtime')}")
    arm = sorted(s[0] for s in starts)
    print(f"start to armed, warm cache (3 runs): median {arm[1]:.2f} s (min {arm[0]:.2f}, max {arm[2]:.2f}); "
          f"the daemon's warm-up {sorted(s[1] for s in starts)[1]:.2f} s")


if __name__ == "__main__":
    main()
