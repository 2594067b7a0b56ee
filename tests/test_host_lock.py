"""One host, several daemons: the host-wide CPU/port claims and the shared RT-throttling
reference count, across real processes (an "instance" here is a small Python child,
never the daemon).  The sysctl is a temp file: the real /proc file is never written."""
import json
import os
import signal
import subprocess
import sys

import pytest

from maglevd.daemon import host_lock, rt_host
from maglevd.daemon.host_lock import HostClaim, HostConflict
from maglevd.daemon.runtime_dir import AlreadyRunning

REAL_SYSCTL = "/proc/sys/kernel/sched_rt_runtime_us"

# A stand-in instance: reads one JSON command a line from stdin, answers one JSON line.
CHILD = r"""
import json, sys
from maglevd.daemon import host_lock, rt_host
rt_host.THROTTLE_PATH, rt_host.PERIOD_PATH = sys.argv[1], sys.argv[2]
claim = hold = None
for line in sys.stdin:
    cmd = json.loads(line)
    try:
        if cmd["do"] == "claim":
            claim = host_lock.HostClaim.acquire(cmd["cpu"], cmd["ports"], cmd["runtime_dir"], "/etc/a.yaml")
            out = claim.describe()
        elif cmd["do"] == "disable":
            out, hold = rt_host.disable_throttling()
        elif cmd["do"] == "restore":
            out = rt_host.restore_throttling(hold)
    except host_lock.HostConflict as e:
        out = "conflict: " + str(e)
    print(json.dumps(out), flush=True)
"""


class Instance:
    """A child process holding claims or a throttling hold until told otherwise or killed."""

    def __init__(self, sysctl):
        self.proc = subprocess.Popen([sys.executable, "-c", CHILD, sysctl, sysctl + ".period"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.pid = self.proc.pid

    def __call__(self, do, **kw):
        self.proc.stdin.write(json.dumps(dict(kw, do=do)) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(10)


@pytest.fixture
def host(tmp_path, monkeypatch):
    """A private host directory and sysctl files for this test, here and in the children."""
    with open(REAL_SYSCTL) as f:
        real_before = f.read()
    monkeypatch.setenv("MAGLEVD_HOST_DIR", str(tmp_path / "host"))
    sysctl = tmp_path / "sched_rt_runtime_us"
    sysctl.write_text("950000\n")
    (tmp_path / "sched_rt_runtime_us.period").write_text("1000000\n")
    monkeypatch.setattr(rt_host, "THROTTLE_PATH", str(sysctl))
    monkeypatch.setattr(rt_host, "PERIOD_PATH", str(sysctl) + ".period")
    children = []

    def spawn():
        children.append(Instance(str(sysctl)))
        return children[-1]
    yield sysctl, spawn
    for c in children:
        c.close()
    with open(REAL_SYSCTL) as f:
        assert f.read() == real_before


# -- CPU and port claims ---------------------------------------------------------------

def test_second_instance_on_the_same_cpu_or_port_is_refused_naming_the_first(host, tmp_path):
    _, spawn = host
    a = spawn()
    assert a("claim", cpu=1, ports={"telemetry.endpoint": 29872}, runtime_dir="/run/a").startswith("CPU 1")
    with pytest.raises(HostConflict) as e:
        HostClaim.acquire(1, {}, "/run/b", "/etc/b.yaml")
    msg = str(e.value)
    assert msg.startswith(f"CPU 1 is the loop CPU of maglevd pid {a.pid} (runtime dir /run/a, config /etc/a.yaml, since ")
    assert msg.endswith("set daemon.cpu to another CPU or stop it")
    with pytest.raises(HostConflict, match=f"TCP port 29872 \\(foxglove.port\\) is the telemetry.endpoint of "
                                           f"maglevd pid {a.pid} .*set foxglove.port to another port or stop it"):
        HostClaim.acquire(0, {"foxglove.port": 29872}, "/run/b", "/etc/b.yaml")
    b = spawn()                                 # the same from a third process
    assert b("claim", cpu=1, ports={}, runtime_dir="/run/b").startswith(f"conflict: CPU 1 is the loop CPU of "
                                                                         f"maglevd pid {a.pid}")
    assert issubclass(HostConflict, AlreadyRunning) and issubclass(HostConflict, RuntimeError)   # `maglevd run` prints it


def test_a_killed_instances_claims_are_free_and_a_refused_claim_takes_nothing(host):
    _, spawn = host
    a = spawn()
    a("claim", cpu=1, ports={"telemetry.endpoint": 29872}, runtime_dir="/run/a")
    with pytest.raises(HostConflict):
        HostClaim.acquire(0, {"foxglove.port": 28765, "telemetry.endpoint": 29872}, "/run/b", None)
    with HostClaim.acquire(0, {"foxglove.port": 28765}, "/run/b", None):       # all or nothing: 0 and 28765 free
        pass
    a.kill()
    with HostClaim.acquire(1, {"telemetry.endpoint": 29872}, "/run/b", None) as claim:
        assert claim.describe().startswith("CPU 1, port 29872 (telemetry.endpoint) in ")
    claim = HostClaim.acquire(1, {}, "/run/c", None)           # released by the with
    claim.release()
    claim.release()


def test_one_instance_naming_one_port_twice_is_refused(host):
    with pytest.raises(HostConflict, match="telemetry.endpoint and foxglove.port both use TCP port 9872"):
        HostClaim.acquire(0, {"telemetry.endpoint": 9872, "foxglove.port": 9872}, "/run/a", None)


def test_the_ports_a_config_binds_and_the_loop_cpu(config):
    assert host_lock.ports_from_config(config, "ipc:///run/maglevd/control.sock") == {"telemetry.endpoint": 9872}
    config["foxglove"]["enabled"] = True
    assert host_lock.ports_from_config(config, "tcp://127.0.0.1:7000") == {
        "daemon.control_endpoint": 7000, "telemetry.endpoint": 9872, "foxglove.port": 8765}
    config["foxglove"]["port"], config["telemetry"]["endpoint"] = 0, "tcp://127.0.0.1:*"
    assert host_lock.ports_from_config(config, "ipc://x") == {}
    config["telemetry"]["enabled"] = False
    assert host_lock.ports_from_config(config, "ipc://x") == {}
    assert host_lock.loop_cpu(-1) == max(os.sched_getaffinity(0))
    assert host_lock.loop_cpu(0) == 0


def test_host_dir_default_and_override(tmp_path, monkeypatch):
    monkeypatch.setenv("MAGLEVD_HOST_DIR", str(tmp_path / "h"))
    assert host_lock.host_dir() == str(tmp_path / "h")
    assert os.stat(tmp_path / "h").st_mode & 0o077 == 0


# -- RT throttling, reference-counted across instances -----------------------------------

def test_throttling_is_restored_by_the_last_instance_out(host):
    sysctl, spawn = host
    a, b = spawn(), spawn()
    assert a("disable") == "turned off for this run (was 950000 us)"
    assert sysctl.read_text() == "-1"
    assert b("disable").startswith(f"off, shared with maglevd pid {a.pid}")
    assert a("restore") == f"left off for maglevd pid {b.pid}"
    assert sysctl.read_text() == "-1"
    assert b("restore") == "restored (950000 us)"
    assert sysctl.read_text() == "950000"
    assert rt_host.restore_throttling(None) is None


def test_throttling_left_off_by_a_killed_instance_is_restored(host):
    sysctl, spawn = host
    a = spawn()
    a("disable")
    a.kill()
    assert sysctl.read_text() == "-1"
    b = spawn()
    assert b("disable").startswith("off: left off by a maglevd that was killed (stale state); 950000 us restored")
    assert sysctl.read_text() == "-1"
    assert b("restore") == "restored (950000 us)"
    assert sysctl.read_text() == "950000"


def test_an_instance_that_keeps_throttling_recovers_a_killed_ones_change(host):
    sysctl, spawn = host
    a = spawn()
    a("disable")
    assert rt_host.recover_throttling() is None             # a is alive: its change stands
    a.kill()
    assert rt_host.recover_throttling() == "stale state left by a killed maglevd: restored (950000 us)"
    assert sysctl.read_text() == "950000"
    assert rt_host.recover_throttling() is None


def test_throttling_off_by_the_hosts_own_setting_is_left_alone(host):
    sysctl, _ = host
    sysctl.write_text("-1")
    assert rt_host.disable_throttling() == ("off", None)
    assert rt_host.recover_throttling() is None
    assert sysctl.read_text() == "-1"


def test_several_holds_in_one_process(host):
    sysctl, _ = host
    _, first = rt_host.disable_throttling()
    outcome, second = rt_host.disable_throttling()
    assert outcome.startswith(f"off, shared with maglevd pid {os.getpid()}")
    rt_host.restore_throttling(first)
    assert sysctl.read_text() == "-1"
    rt_host.restore_throttling(second)
    rt_host.restore_throttling(second)                       # twice: nothing more
    assert sysctl.read_text() == "950000"
