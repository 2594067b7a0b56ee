"""The real-time daemon through its CLI, in subprocesses, sim backend at 10 kHz."""
import json
import os
import signal
import socket
import subprocess
import sys
import time

import msgpack
import numpy as np
import pytest
import yaml
import zmq

from maglevd.net.control_client import request
from tests.conftest import DAEMON_RATE, REPO, cli
from tests.mcap_read import longest_stall, read_log, summary

RATE = DAEMON_RATE


def _status(env):
    return request(env["control"], {"cmd": "status"}, 5.0)["status"]


def test_start_status_telemetry_gains_stop(daemon_env):
    env = daemon_env
    r = cli(env, "start", "--config", env["config"], "--log", env["log"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "started, pid" in r.stdout
    try:
        st = _status(env)
        assert st["state"] == "running" and st["controller"] == "pid_kinematic"
        assert {"sched_fifo", "cpu_affinity", "mlockall", "rt_throttling"} <= set(st["realtime"])
        assert st["rate_hz"] == RATE
        assert oct(os.stat(env["rdir"]).st_mode & 0o777) == "0o700"
        assert oct(os.stat(env["rdir"] / "control.sock").st_mode & 0o777) == "0o600"

        # a second start is refused
        r2 = cli(env, "start", "--config", env["config"], "--log", str(env["tmp"] / "second.mcap"))
        assert r2.returncode == 1 and "already running" in r2.stderr

        # telemetry reaches a real SUB socket
        ctx = zmq.Context.instance()
        sub = ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"maglev/")
        sub.setsockopt(zmq.RCVTIMEO, 5000)
        sub.connect(env["telemetry"])
        topics = set()
        samples = []
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (len(samples) < 50 or "maglev/status" not in topics):
            topic, payload = sub.recv_multipart()
            topics.add(topic.decode())
            if topic == b"maglev/sample":
                samples.append(msgpack.unpackb(payload))
        sub.close(0)
        assert "maglev/status" in topics and len(samples) >= 50
        seqs = [s["seq"] for s in samples]
        assert all(b - a == 10 for a, b in zip(seqs, seqs[1:]))          # 1 kHz of 10 kHz, in order
        assert set(samples[0]["pose"]) == {"X", "theta", "Z", "phi", "psi"}
        assert _status(env)["realtime"]["telemetry_packer"] == "native (no GIL)"

        # a live gain change: the reference of X moves to 30 um at one sample
        r = cli(env, "gains", "set", "controller.reference.X=3e-5")
        assert r.returncode == 0, r.stderr
        applied = int(r.stdout.split("sample")[1])
        # invalid gains are refused with the key named, and the loop goes on
        before = _status(env)["cycles"]
        for bad, key in (("controller.pid.kinematic.kp=[1,2]", "controller.pid.kinematic.kp"),
                         ("controller.adaptive.gamma.v3=-1", "controller.adaptive.gamma.v3"),
                         ("plant.payload_mass=1", "plant.payload_mass"),
                         ("controller.nonsense=1", "controller.nonsense")):
            rb = cli(env, "gains", "set", bad)
            assert rb.returncode == 2 and key in rb.stderr, rb.stderr
        # malformed and unknown requests get an error reply
        for raw in (b"\xc1\xff garbage", msgpack.packb([1, 2, 3]), msgpack.packb({"cmd": "reboot"}),
                    msgpack.packb({"cmd": "set_gains", "values": 5}), b"\x00" * (200 * 1024)):
            reply = request(env["control"], raw, 5.0)
            assert reply["ok"] is False and reply["error"]
        time.sleep(0.3)
        assert _status(env)["cycles"] > before
        assert _status(env)["state"] == "running"
        # switch controller, bumpless, live
        r = cli(env, "switch", "adaptive")
        assert r.returncode == 0, r.stderr
        time.sleep(0.5)
        st = _status(env)
        assert st["controller"] == "adaptive"
        r = cli(env, "status", "--json")
        assert r.returncode == 0 and '"state": "running"' in r.stdout
    finally:
        stop = cli(env, "stop")
    assert stop.returncode == 0, stop.stderr

    samples = read_log(env["log"], "/maglev/sample")
    seq = np.array([s.seq for s in samples])
    np.testing.assert_array_equal(seq, np.arange(len(seq)))                 # no gaps
    t = np.array([s.t for s in samples])
    assert abs(len(seq) - ((t[-1] - t[0]) * RATE + 1)) <= 0.01 * len(seq)  # count matches rate x time
    events = read_log(env["log"], "/maglev/event")
    kinds = [e["kind"] for e in events]
    assert "gains" in kinds and "switch" in kinds and kinds[-1] in ("state", "stop")
    gain_event = next(e for e in events if e["kind"] == "gains")
    assert f'"sample": {applied}' in gain_event["detail"]
    ctrl = read_log(env["log"], "/maglev/controller/pid_kinematic")
    refs = np.array([m.ref[0] for m in ctrl])
    # the kinematic PID ramps X (its own controller.reference_rate.X, 30 mm/s): in from the
    # pose it starts at (the soft start), then, from the applied sample, 30 um in about 1.4 ms
    first = int(np.flatnonzero(refs == 0.0)[-1]) + 1
    assert 0.0 < refs[first] < 3e-5 and refs[-1] == pytest.approx(3e-5)
    assert np.all(np.diff(refs[first - 1:]) >= 0.0)
    # the reference changed exactly at the applied sample
    assert int(round((ctrl[first].t - ctrl[0].t) * RATE)) == pytest.approx(applied, abs=2)
    assert summary(env["log"]).statistics.channel_message_counts     # summary and footer are there
    # the log describes the controller exactly, through the gain change and the switch
    v = cli(env, "replay", env["log"], "--verify")
    assert v.returncode == 0 and "PASS" in v.stdout, v.stdout + v.stderr


def test_sigterm_stops_cleanly_with_a_valid_log(daemon_env):
    env = daemon_env
    proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", env["config"],
                             "--log", env["log"]], env=env["env"], cwd=REPO, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if _status(env)["state"] == "running":
                break
        except Exception:
            time.sleep(0.2)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    samples = read_log(env["log"], "/maglev/sample")
    assert len(samples) > 0.3 * RATE
    events = read_log(env["log"], "/maglev/event")
    stop = next(e for e in events if e["kind"] == "stop")
    assert "SIGTERM" in stop["detail"]


def test_bad_config_refused_before_the_daemon_starts(daemon_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("daemon:\n  overrun_policy: sometimes\n")
    for cmd in ("run", "start"):
        r = cli(daemon_env, cmd, "--config", str(bad), "--log", str(tmp_path / "x.mcap"))
        assert r.returncode == 2 and "daemon.overrun_policy" in r.stderr and str(bad) in r.stderr
        assert not (tmp_path / "x.mcap").exists()
    remote = tmp_path / "remote.yaml"
    remote.write_text("telemetry:\n  endpoint: tcp://0.0.0.0:9872\n")
    r = cli(daemon_env, "run", "--config", str(remote), "--log", str(tmp_path / "y.mcap"))
    assert r.returncode == 2 and "allow_remote" in r.stderr


def _run_notified(env, tmp_path, config, duration_s, watchdog_usec):
    """`maglevd run` with a real sd_notify datagram socket and WATCHDOG_USEC; returns
    ((monotonic time, message) for every datagram, the monotonic time the process
    was seen to have exited)."""
    sock_path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(sock_path)
    sock.settimeout(0.01)
    e = dict(env["env"], NOTIFY_SOCKET=sock_path, WATCHDOG_USEC=str(watchdog_usec))
    proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", str(config), "--log", env["log"],
                             "--duration", str(duration_s)], env=e, cwd=REPO, stderr=subprocess.PIPE, text=True)
    got = []
    try:
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                got.append((time.monotonic(), sock.recv(4096).decode()))
            except socket.timeout:
                pass
        exited = time.monotonic()
    finally:
        proc.wait(timeout=60)
        sock.close()
    assert proc.returncode == 0, proc.stderr.read()
    return got, exited


def test_watchdog_is_withheld_while_the_loop_stalls(daemon_env, tmp_path):
    env = daemon_env
    cfg = yaml.safe_load(open(env["config"]))
    cfg["sim"] = {"events": [{"t": 1.0, "kind": "card_hang", "value": 1.5}]}   # the card stops answering
    path = tmp_path / "hang.yaml"
    path.write_text(yaml.safe_dump(cfg))
    got, _ = _run_notified(env, tmp_path, path, 4, 100000)                     # ping every 50 ms
    messages = [m for _, m in got]
    assert any(m.startswith("READY=1") for m in messages)
    assert any("STOPPING=1" in m for m in messages)
    pings = [t for t, m in got if m.strip() == "WATCHDOG=1"]
    assert len(pings) > 10
    gaps = np.diff(pings)
    assert gaps.max() > 1.0                     # withheld for the 1.5 s the loop was stuck
    assert np.sum(gaps > 1.0) == 1              # once, and pinging again afterwards
    after = [t for t in pings if t > pings[int(np.argmax(gaps))]]
    assert len(after) >= 3


def test_a_host_stall_past_the_card_watchdog_is_not_a_coil_fault(daemon_env, tmp_path):
    """The loop stalls 8 ms (a shared VM does that): the card's own watchdog drives
    0 V after its 5 ms, the coils' currents decay, and the safety monitor's coil
    model must see that 0 V too.  It did not, and a restarted systemd unit latched
    coil_mismatch on IA this way (tests/test_systemd.py in CI)."""
    cfg = yaml.safe_load(open(daemon_env["config"]))
    cfg["safety"] = {"enabled": True}
    cfg["hal"] = {"card_watchdog_ms": 5.0}
    cfg["daemon"] = {"fault_after_overruns": 20, "overrun_policy": "skip"}
    cfg["sim"] = {"events": [{"t": 1.5, "kind": "card_hang", "value": 0.008}]}
    path = tmp_path / "stall.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(daemon_env, "run", "--config", str(path), "--log", daemon_env["log"], "--duration", "3")
    truth = read_log(daemon_env["log"], "/sim/truth")
    assert truth[-1].card_watchdog_trips >= 1, "the stall did not outlast the card's watchdog"
    fault_events = [e for e in read_log(daemon_env["log"], "/maglev/event") if e["kind"] == "fault"]
    faults = [json.loads(e["detail"])["cause"] for e in fault_events]
    assert "coil_mismatch" not in faults, (fault_events, r.stderr)
    # At 0 V the carrier stays in range for 0.15 s and leaves it by 0.2 s (measured with
    # longer card_hang values); a host that stalls the loop that long on top of the
    # injected 8 ms (CI did once) loses the carrier for real, and the range fault is right.
    stall_s, stall_at = longest_stall(daemon_env["log"])
    if stall_s < 0.12:
        assert r.returncode == 0, (r.stderr, fault_events, stall_s, stall_at)
        assert faults == [], (fault_events, stall_s, stall_at)
    else:
        assert set(faults) <= {"sensor_range", "travel"}, (fault_events, stall_s, stall_at)


def test_the_watchdog_is_fed_while_the_daemon_shuts_down(daemon_env, tmp_path):
    """After the loop has ended the daemon still closes its threads and its log (on a
    slow host over a second), and systemd's watchdog keeps running until the process
    exits (a unit stopped that way ended as Result=watchdog, tests/test_systemd.py):
    pings go on after STOPPING=1, the last within 1.5 s of the exit, under the unit's
    WatchdogSec=2 (what is left is the interpreter's own teardown)."""
    got, exited = _run_notified(daemon_env, tmp_path, daemon_env["config"], 2, 40000)   # ping every 20 ms
    stopping = next(t for t, m in got if "STOPPING=1" in m)
    pings = [t for t, m in got if m.strip() == "WATCHDOG=1"]
    assert pings[-1] > stopping, (exited - stopping, exited - pings[-1])
    assert exited - pings[-1] < 1.5, (exited - stopping, exited - pings[-1])


def _wait_running(env, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            st = _status(env)
            if st["state"] in ("running", "fault"):
                return st
        except Exception:
            pass
        time.sleep(0.2)
    raise AssertionError("the daemon did not start")


def test_a_full_disk_stops_logging_not_control(daemon_env):
    """The log file may grow to 3 MB (RLIMIT_FSIZE, as a full filesystem would stop it)."""
    import resource
    env = daemon_env

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)          # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (3_000_000, 3_000_000))
    proc = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", env["config"], "--log",
                             env["log"]], env=env["env"], cwd=REPO, stderr=subprocess.PIPE, text=True,
                            preexec_fn=limit_file_size)
    try:
        _wait_running(env)
        deadline = time.monotonic() + 60
        st = _status(env)
        while st["log_error"] is None and time.monotonic() < deadline:
            time.sleep(0.2)
            st = _status(env)
        assert st["log_error"] and "File too large" in st["log_error"]
        cycles = st["cycles"]
        time.sleep(1.0)
        st = _status(env)
        assert st["state"] == "running" and st["cycles"] > cycles + 5000     # still controlling at 10 kHz
        assert st["dropped_log"] > 0
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "logging stopped" in err
    from maglevd.log.recover import recover_log
    r = recover_log(env["log"], str(env["tmp"] / "recovered.mcap"))           # what reached the disk
    assert r["samples"] > 0 and r["seq_gaps"] == 0


def test_reset_rearms_only_once_the_cause_is_gone(daemon_env, tmp_path):
    env = daemon_env
    cfg = yaml.safe_load(open(env["config"]))
    cfg["safety"] = {"enabled": True}
    # a vertical sensor: in the safe state the carrier rests laterally on a stop, where a
    # lateral sensor may sit at its 0 V rail, which no reset can tell from a dead one
    cfg["sim"] = {"events": [{"t": 1.0, "kind": "sensor_dropout", "channel": 1, "value": 0.0, "duration": 4.0}]}
    path = tmp_path / "dropout.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(env, "start", "--config", str(path), "--log", env["log"])
    assert r.returncode == 0, r.stderr
    try:
        deadline = time.monotonic() + 30
        while _status(env)["state"] != "fault" and time.monotonic() < deadline:
            time.sleep(0.1)
        st = _status(env)
        assert st["state"] == "fault" and st["fault"]["cause"] in ("sensor_jump", "sensor_range")
        refused = cli(env, "reset")                     # the sensor still reads 0 V
        assert refused.returncode == 1 and "still present" in refused.stderr
        assert _status(env)["state"] == "fault"
        deadline = time.monotonic() + 30                # the dropout ends 4 s after it began
        while time.monotonic() < deadline:
            ok = cli(env, "reset")
            if ok.returncode == 0:
                break
            time.sleep(0.5)
        assert ok.returncode == 0, ok.stderr
        assert _status(env)["state"] == "running"
    finally:
        cli(env, "stop")
    kinds = [e["kind"] for e in read_log(env["log"], "/maglev/event")]
    assert "fault" in kinds and "reset" in kinds
