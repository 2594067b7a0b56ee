"""Starting and stopping the daemon as a user meets it: busy ports, a start that
times out, a run that ends on a fault, switch while faulted, status into a pipe."""
import os
import re
import socket
import subprocess
import sys
import time

import yaml

from maglevd.net.control_client import request
from tests.conftest import REPO, cli


def _write(env, name, cfg):
    path = env["tmp"] / name
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


def _config(env):
    return yaml.safe_load(open(env["config"]))


def test_a_busy_telemetry_port_is_refused_before_anything_is_compiled(daemon_env):
    env = daemon_env
    port = int(env["telemetry"].rsplit(":", 1)[1])
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen()
        r = cli(env, "run", "--config", env["config"], "--log", env["log"], "--duration", "1")
    assert r.returncode == 2, r.stderr
    assert "telemetry.endpoint" in r.stderr and "cannot bind" in r.stderr and "Traceback" not in r.stderr
    assert "warming up" not in r.stderr                       # refused before the warm-up
    assert not os.path.exists(env["log"])                     # and before any log was opened


def test_a_start_that_times_out_leaves_no_daemon_behind(daemon_env):
    env = daemon_env
    r = cli(env, "start", "--config", env["config"], "--log", env["log"], "--timeout", "0.05")
    assert r.returncode == 1
    m = re.search(r"stopped it \(pid (\d+)\)", r.stderr)
    assert m, r.stderr
    pid = int(m.group(1))
    time.sleep(0.2)
    try:
        os.kill(pid, 0)
        alive = open(f"/proc/{pid}/stat").read().split()[2] != "Z"
    except ProcessLookupError:
        alive = False
    assert not alive, f"pid {pid} still running"


def test_run_that_ends_on_a_fault_says_so(daemon_env):
    env = daemon_env
    cfg = _config(env)
    cfg["controller"] = {"type": "none"}            # open loop: the carrier runs onto a stop
    cfg["safety"] = {"enabled": True}
    cfg["plant"] = {"initial": {"X": 5e-4}}
    r = cli(env, "run", "--config", _write(env, "open.yaml", cfg), "--log", env["log"], "--duration", "1.5")
    assert r.returncode == 3, r.stderr
    assert re.search(r"stopped on a fault: (sensor_range|travel)", r.stderr), r.stderr


def test_switch_while_faulted_chooses_what_runs_after_reset(daemon_env):
    env = daemon_env
    cfg = _config(env)
    cfg["controller"] = {"type": "none"}
    cfg["safety"] = {"enabled": True}
    cfg["plant"] = {"initial": {"X": 5e-4}}
    r = cli(env, "start", "--config", _write(env, "open.yaml", cfg), "--log", env["log"])
    assert r.returncode == 0, r.stderr
    try:
        deadline = time.monotonic() + 30
        while request(env["control"], {"cmd": "status"}, 5.0)["status"]["state"] != "fault":
            assert time.monotonic() < deadline
            time.sleep(0.1)
        r = cli(env, "switch", "adaptive")
        assert r.returncode == 0, r.stderr
        st = request(env["control"], {"cmd": "status"}, 5.0)["status"]
        assert st["state"] == "fault" and st["controller"] == "adaptive" and st["gains"]["type"] == "adaptive"
        # and status into a pipe that closes early: no traceback
        p = subprocess.run(f"{sys.executable} -m maglevd.cli status --endpoint {env['control']} | head -1",
                           shell=True, capture_output=True, text=True, env=env["env"], cwd=REPO, timeout=60)
        assert p.stdout.startswith("state") and "Traceback" not in p.stderr, p.stderr
    finally:
        cli(env, "stop")


def test_a_second_daemon_on_the_same_cpu_is_refused_naming_the_first(daemon_env):
    env = daemon_env
    r = cli(env, "start", "--config", env["config"], "--log", env["log"])
    assert r.returncode == 0, r.stderr
    try:
        other = dict(env["env"], MAGLEVD_RUNTIME_DIR=str(env["tmp"] / "run2"))     # same host dir, other runtime dir
        cfg = _config(env)
        cfg["telemetry"] = {"endpoint": "tcp://127.0.0.1:0"}                        # not the same port: the CPU clashes
        p = subprocess.run([sys.executable, "-m", "maglevd.cli", "run", "--config", _write(env, "two.yaml", cfg),
                            "--log", str(env["tmp"] / "two.mcap"), "--duration", "1"], capture_output=True,
                           text=True, env=other, cwd=REPO, timeout=120)
        first = request(env["control"], {"cmd": "status"}, 5.0)["status"]["pid"]
        assert p.returncode == 1 and f"pid {first}" in p.stderr and "daemon.cpu" in p.stderr, p.stderr
    finally:
        cli(env, "stop")


def test_a_sigterm_just_after_the_warm_up_still_restores_rt_throttling(daemon_env):
    """From the warm-up on, the daemon has changed the host (RT throttling off): a
    SIGTERM that arrives before the loop runs must still end in the clean stop
    that puts the host's setting back (it used to kill the process with it off)."""
    import signal
    env = daemon_env
    before = open("/proc/sys/kernel/sched_rt_runtime_us").read()
    p = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "run", "--config", env["config"], "--log", env["log"],
                          "--duration", "30"], env=env["env"], cwd=REPO, stderr=subprocess.PIPE, text=True)
    for line in p.stderr:
        if "warm-up" in line and " s" in line:
            p.send_signal(signal.SIGTERM)             # in the window after the warm-up, before the loop
            break
    out = p.communicate(timeout=60)[1]
    assert p.returncode == 0, out
    assert open("/proc/sys/kernel/sched_rt_runtime_us").read() == before
