"""Soak test of the daemon (not CI): 20 kHz on the simulated stage for an hour.

What a lab's service sees in a month, compressed: 3 telemetry subscribers
connecting and leaving, a gain change every second, a controller switch every
minute, an injected fault every 10 minutes followed by a reset, and log
rotation with retention on.  Sampled every 15 s: the daemon's RSS and its
anonymous and huge-page memory (/proc/PID/smaps_rollup), and the log
directory's size.  Prints, at the end: samples, drops, overruns, faults and
resets, log sizes, the memory over time and its growth rate after the
warm-up (least squares, MiB per hour).

    python scripts/soak.py [--seconds 3600] [--rate 20000] [--warmup 300]
"""
import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# every 10 minutes one of configs/faults/, on a vertical sensor (channel 1) where it is a sensor
# fault: in the 0 V safe state the carrier rests on a lateral stop, where a lateral sensor may sit
# at its rail (README: safety)
FAULTS = [
    {"kind": "adc_glitch", "channel": 1, "value": 3000.0, "duration": 0.001},
    {"kind": "noise_burst", "channel": 1, "value": 200e-6, "duration": 0.05},
    {"kind": "sensor_dropout", "channel": 1, "value": 0.0, "duration": 0.5},
    {"kind": "coil_open", "channel": 3, "value": 0.0, "duration": 0.5},
    {"kind": "amp_saturation", "channel": 0, "value": 9.0, "duration": 0.5},
    {"kind": "sensor_stuck", "channel": 1, "value": 0.0, "duration": 0.5},
    {"kind": "payload_step", "channel": 0, "value": 0.25},     # payload_drop.yaml: a 250 g payload on,
    {"kind": "payload_step", "channel": 0, "value": 0.0},      # then off (a disturbance, not a fault)
]


def memory_kib(pid):
    """(VmRSS, Anonymous, AnonHugePages) in KiB."""
    out = {}
    try:
        for name in ("status", "smaps_rollup"):
            with open(f"/proc/{pid}/{name}") as f:
                for line in f:
                    key, _, rest = line.partition(":")
                    if key in ("VmRSS", "Anonymous", "AnonHugePages"):
                        out[key] = int(rest.split()[0])
    except OSError:
        pass
    return out.get("VmRSS", 0), out.get("Anonymous", 0), out.get("AnonHugePages", 0)


def dir_mb(path):
    total = 0
    for name in os.listdir(path):
        try:
            total += os.path.getsize(os.path.join(path, name))
        except OSError:
            pass
    return total / 1e6


def subscriber_churn(endpoint, stop, counts):
    import zmq
    ctx = zmq.Context.instance()
    rnd = random.Random(1)
    while not stop.is_set():
        sub = ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"maglev/")
        sub.setsockopt(zmq.RCVTIMEO, 100)
        sub.connect(endpoint)
        until = time.monotonic() + rnd.uniform(0.2, 3.0)
        while time.monotonic() < until and not stop.is_set():
            try:
                sub.recv_multipart()
                counts["messages"] += 1
            except zmq.Again:
                pass
        sub.close(0)
        counts["sessions"] += 1
        stop.wait(rnd.uniform(0.0, 1.0))


def growth_mib_per_h(series, warmup_s):
    t = np.array([s[0] for s in series if s[0] >= warmup_s])
    v = np.array([s[1] for s in series if s[0] >= warmup_s]) / 1024
    if len(t) < 3:
        return float("nan")
    return float(np.polyfit(t / 3600, v, 1)[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3600.0)
    ap.add_argument("--rate", type=float, default=20000.0)
    ap.add_argument("--subscribers", type=int, default=3)
    ap.add_argument("--warmup", type=float, default=300.0, help="memory growth is fitted after this")
    ap.add_argument("--fault-every", type=float, default=600.0)
    ap.add_argument("--dir", help="where the logs go (default a temporary directory)")
    a = ap.parse_args()
    from maglevd.net.control_client import request
    d = a.dir or tempfile.mkdtemp(prefix="maglevd-soak-")
    logdir = os.path.join(d, "log")
    os.makedirs(logdir, exist_ok=True)
    port = 31000 + os.getpid() % 1000
    events = [dict(f, t=a.fault_every * (k + 1)) for k, f in enumerate(FAULTS * 10)
              if a.fault_every * (k + 1) < a.seconds - 30]
    cfg = {"loop": {"rate_hz": a.rate}, "controller": {"type": "adaptive"},
           "telemetry": {"endpoint": f"tcp://127.0.0.1:{port}"},
           "log": {"rotate_mb": 200, "max_total_mb": 2000, "min_free_mb": 1000},
           "sim": {"events": events}}
    cfg_path = os.path.join(d, "soak.yaml")
    with open(cfg_path, "w") as f:
        json.dump(cfg, f)                      # JSON is YAML
    env = dict(os.environ, MAGLEVD_RUNTIME_DIR=os.path.join(d, "run"), PYTHONPATH=REPO)
    control = f"ipc://{os.path.join(d, 'run', 'control.sock')}"
    proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", cfg_path, "--log",
                             os.path.join(logdir, "soak.mcap"), "--duration", str(a.seconds)], env=env,
                            stderr=subprocess.PIPE, text=True)
    while True:
        try:
            if request(control, {"cmd": "status"}, 0.5)["status"]["state"] in ("running", "fault"):
                break
        except Exception:
            if proc.poll() is not None:
                sys.exit(f"soak: the daemon exited: {proc.stderr.read()[-2000:]}")
            time.sleep(0.5)
    stop = threading.Event()
    counts = {"messages": 0, "sessions": 0}
    subs = [threading.Thread(target=subscriber_churn, args=(f"tcp://127.0.0.1:{port}", stop, counts))
            for _ in range(a.subscribers)]
    for t in subs:
        t.start()
    t0 = time.monotonic()
    memory, dir_max, next_mem = [], 0.0, 0.0
    changes = refused = switches = 0
    faults, resets, last = [], [], None
    kp = ([9733.2, 1521.8, 3.7846e5, 18044, 38430], [9000.0, 1400.0, 3.6e5, 17000, 36000])
    names = ("pid", "adaptive")
    fault_seen = None
    while proc.poll() is None:
        el = time.monotonic() - t0
        try:
            r = request(control, {"cmd": "set_gains", "values": {"controller.pid.kinematic.kp": kp[changes % 2]}},
                        2.0)
            changes += 1
            refused += 0 if r.get("ok") else 1
            if el // 60 > switches:
                request(control, {"cmd": "switch", "controller": names[switches % 2]}, 2.0)
                switches += 1
            last = request(control, {"cmd": "status"}, 2.0)["status"]
            if last["state"] == "fault" and fault_seen is None:
                fault_seen = (el, last["fault"])
                faults.append(fault_seen)
            if fault_seen is not None and el - fault_seen[0] > 1.0:        # the injected fault's cause has passed
                r = request(control, {"cmd": "reset"}, 5.0)
                if r.get("ok"):
                    resets.append((el, fault_seen[1]["cause"], round(el - fault_seen[0], 1)))
                    fault_seen = None
                elif el - fault_seen[0] > 30:
                    resets.append((el, fault_seen[1]["cause"], f"refused: {r.get('error')}"))
                    fault_seen = None
        except Exception:
            pass
        if el >= next_mem:
            rss, anon, huge = memory_kib(proc.pid)
            if rss:
                memory.append((el, rss, anon, huge))
            dir_max = max(dir_max, dir_mb(logdir))
            next_mem = el + 15.0
        time.sleep(1.0)
    stop.set()
    for t in subs:
        t.join()
    err = proc.stderr.read()
    files = sorted(os.listdir(logdir))
    print(f"soak: {a.seconds:.0f} s at {a.rate:.0f} Hz, exit {proc.returncode}, logs in {logdir}")
    if last:
        lat, exe = last["lateness_us"], last["exec_us"]
        print(f"samples {last['cycles']}, logged {last['samples_logged']}, dropped {last['dropped_log']}, "
              f"paused {last.get('paused_samples', 0)}, overruns {last['overruns']}, telemetry dropped "
              f"{last['dropped_telemetry']}")
        print(f"lateness us  p50 {lat['p50']:.1f}  p99 {lat['p99']:.1f}  p99.9 {lat['p999']:.1f}  max {lat['max']:.1f}")
        print(f"execution us p50 {exe['p50']:.1f}  p99 {exe['p99']:.1f}  p99.9 {exe['p999']:.1f}  max {exe['max']:.1f}")
    print(f"gain changes {changes} ({refused} refused), switches {switches}, subscriber sessions "
          f"{counts['sessions']}, telemetry messages received {counts['messages']}")
    print(f"faults injected {len(events)}, seen {len(faults)}: " + "; ".join(
        f"{t:.0f} s {f['cause']}" for t, f in faults))
    print("resets: " + "; ".join(f"{t:.0f} s {c} after {dt} s" for t, c, dt in resets))
    print(f"log directory: max {dir_max:.0f} MB (bound 2000 MB + the open file), {len(files)} files at the end")
    print("memory (s, RSS MiB, anonymous MiB, AnonHugePages MiB):")
    for el, rss, anon, huge in memory[::max(1, len(memory) // 16)] + memory[-1:]:
        print(f"  {el:7.0f} {rss / 1024:8.1f} {anon / 1024:8.1f} {huge / 1024:8.1f}")
    print(f"growth after {a.warmup:.0f} s: RSS {growth_mib_per_h([(m[0], m[1]) for m in memory], a.warmup):+.2f} MiB/h, "
          f"anonymous {growth_mib_per_h([(m[0], m[2]) for m in memory], a.warmup):+.2f} MiB/h")
    if proc.returncode not in (0, 3):
        print(err[-2000:])


if __name__ == "__main__":
    main()
