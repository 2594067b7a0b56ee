"""Soak test of the daemon (not CI): 20 kHz on the simulated stage for an hour,
telemetry subscribers connecting and leaving, gains changing every second.

Prints, at the end: samples, dropped samples, the timing table, and the daemon's
resident memory at the start, the middle and the end (growth per hour).

    python scripts/soak.py [--seconds 3600] [--rate 20000]
"""
import argparse
import os
import random
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def rss_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3600.0)
    ap.add_argument("--rate", type=float, default=20000.0)
    ap.add_argument("--subscribers", type=int, default=3)
    a = ap.parse_args()
    from maglevd.net.control_client import request
    with tempfile.TemporaryDirectory() as d:
        port = 31000 + os.getpid() % 1000
        cfg = os.path.join(d, "soak.yaml")
        with open(cfg, "w") as f:
            f.write(f"loop: {{rate_hz: {a.rate}}}\ncontroller: {{type: pid}}\n"
                    f"telemetry: {{endpoint: 'tcp://127.0.0.1:{port}'}}\nlog: {{rotate_mb: 500}}\n")
        env = dict(os.environ, MAGLEVD_RUNTIME_DIR=os.path.join(d, "run"), PYTHONPATH=REPO)
        control = f"ipc://{os.path.join(d, 'run', 'control.sock')}"
        proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", cfg, "--log",
                                 os.path.join(d, "soak.mcap"), "--duration", str(a.seconds)], env=env,
                                stderr=subprocess.PIPE, text=True)
        while True:
            try:
                if request(control, {"cmd": "status"}, 0.5)["status"]["state"] in ("running", "fault"):
                    break
            except Exception:
                time.sleep(0.5)
        stop = threading.Event()
        counts = {"messages": 0, "sessions": 0}
        subs = [threading.Thread(target=subscriber_churn, args=(f"tcp://127.0.0.1:{port}", stop, counts))
                for _ in range(a.subscribers)]
        for t in subs:
            t.start()
        t0 = time.monotonic()
        memory = [(0.0, rss_kib(proc.pid))]
        changes, refused, last = 0, 0, None
        kp = ([9733.2, 1521.8, 3.7846e5, 18044, 38430], [9000.0, 1400.0, 3.6e5, 17000, 36000])
        while proc.poll() is None:
            try:
                r = request(control, {"cmd": "set_gains", "values": {"controller.pid.kinematic.kp": kp[changes % 2]}},
                            2.0)
                changes += 1
                refused += 0 if r.get("ok") else 1
                last = request(control, {"cmd": "status"}, 2.0)["status"]
            except Exception:
                pass
            el = time.monotonic() - t0
            if not memory or el - memory[-1][0] >= 60:
                rss = rss_kib(proc.pid) if proc.poll() is None else 0
                if rss:
                    memory.append((el, rss))
            time.sleep(1.0)
        stop.set()
        for t in subs:
            t.join()
        err = proc.stderr.read()
    print(f"soak: {a.seconds:.0f} s at {a.rate:.0f} Hz, exit {proc.returncode}")
    if last:
        lat, exe = last["lateness_us"], last["exec_us"]
        print(f"samples {last['cycles']}, logged {last['samples_logged']}, dropped {last['dropped_log']}, "
              f"overruns {last['overruns']}, state {last['state']}, fault {last['fault']}")
        print(f"lateness us  p50 {lat['p50']:.1f}  p99 {lat['p99']:.1f}  p99.9 {lat['p999']:.1f}  max {lat['max']:.1f}")
        print(f"execution us p50 {exe['p50']:.1f}  p99 {exe['p99']:.1f}  p99.9 {exe['p999']:.1f}  max {exe['max']:.1f}")
    print(f"gain changes {changes} ({refused} refused), subscriber sessions {counts['sessions']}, "
          f"telemetry messages received {counts['messages']}")
    first, mid, end = memory[0][1], memory[len(memory) // 2][1], memory[-1][1]
    span_h = max(memory[-1][0] - memory[1][0], 1.0) / 3600 if len(memory) > 2 else float("nan")
    growth = (end - memory[1][1]) / span_h / 1024 if len(memory) > 2 else float("nan")
    print(f"daemon RSS MiB: start {first / 1024:.0f}, middle {mid / 1024:.0f}, end {end / 1024:.0f}"
          f" (after warm-up: {growth:+.1f} MiB/h)")
    if proc.returncode:
        print(err[-2000:])


if __name__ == "__main__":
    main()
