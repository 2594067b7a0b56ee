"""The service under a real systemd (PID 1 of a private namespace, tests/systemd/ns.sh),
installed as a user would: a venv from /usr/bin/python3 in /opt, linked into
/usr/local/bin, then scripts/install_service.sh.  Skipped, saying why, only where
the namespace cannot be made (not root, no unshare or systemd)."""
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import time

import pytest
import yaml

from tests.conftest import REPO

NS = os.path.join(REPO, "tests", "systemd", "ns.sh")
CONFIG = "/etc/maglevd/maglevd.yaml"


def _why_not():
    if os.geteuid() != 0:
        return "needs root to make a PID + mount namespace"
    for tool in ("unshare", "nsenter", "/lib/systemd/systemd", "/usr/bin/python3"):
        if not shutil.which(tool) and not os.path.exists(tool):
            return f"{tool} is not installed"
    return None


MOUNTED_OVER = ("/tmp", "/var", "/etc", "/usr/local", "/opt", "/run")


def _outside_the_mounts():
    """A directory for the namespace's files that the namespace does not mount over
    (beside the repository, or in the home directory when the clone is in /tmp)."""
    for base in (os.path.join(REPO, ".systemd-test"), os.path.join(os.path.expanduser("~"), ".cache",
                                                                   "maglevd-systemd-test")):
        real = os.path.realpath(base)
        if not any(real == m or real.startswith(m + "/") for m in MOUNTED_OVER):
            os.makedirs(base, exist_ok=True)
            return base
    pytest.skip("no directory outside /tmp, /var, /etc, /usr/local, /opt and /run for the namespace")


class Systemd:
    def __init__(self, d):
        self.d = d
        r = subprocess.run([NS, "boot", str(d)], capture_output=True, text=True, timeout=180)
        if r.returncode != 0:
            pytest.skip(f"the namespace cannot be made here: {r.stderr.strip()[-500:]}")
        self.pid = r.stdout.strip().splitlines()[-1]

    def run(self, *cmd, timeout=120, check=True, input=None):
        r = subprocess.run(["nsenter", "-t", self.pid, "-m", "-p", *cmd], capture_output=True, text=True,
                           timeout=timeout, input=input)
        if check and r.returncode != 0:
            raise AssertionError(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
        return r

    def write(self, path, text):
        self.run("sh", "-c", f"cat > {path}", input=text)

    def show(self, *props):
        out = self.run("systemctl", "show", "maglevd", "-p", ",".join(props)).stdout
        return dict(line.split("=", 1) for line in out.strip().splitlines())

    def status(self):
        r = self.run("/usr/local/bin/maglevd", "status", "--json", "--runtime-dir", "/run/maglevd", check=False,
                     timeout=30)
        return json.loads(r.stdout) if r.returncode == 0 else None

    def wait(self, what, condition, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = condition()
            if value:
                return value
            time.sleep(0.5)
        raise AssertionError(f"timed out waiting for {what}; journal:\n{self.journal()[-3000:]}")

    def journal(self):
        return self.run("journalctl", "-u", "maglevd", "--no-pager", "-o", "cat", check=False).stdout

    def poweroff(self):
        subprocess.run(["nsenter", "-t", self.pid, "-m", "-p", "systemctl", "poweroff"], capture_output=True,
                       timeout=30)
        for _ in range(40):
            if not os.path.exists(f"/proc/{self.pid}"):
                return
            time.sleep(0.5)
        subprocess.run(["kill", "-9", self.pid], capture_output=True)


@pytest.fixture(scope="module")
def installed():
    why = _why_not()
    if why:
        pytest.skip(why)
    d = pathlib.Path(tempfile.mkdtemp(prefix="ns-", dir=_outside_the_mounts()))
    src = d / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", ".venv*", "__pycache__", "build",
                                                             "*.egg-info", "*.mcap", ".systemd-test"))
    sd = Systemd(d / "ns")
    try:
        sd.run("/usr/bin/python3", "-m", "venv", "/opt/maglevd")
        # --no-compile: the service writes the bytecode of what it imports on its first start;
        # compiling all of scipy's, pandas' and pyarrow's up front took 12 of the install's 29 s
        sd.run("/opt/maglevd/bin/pip", "install", "-q", "--no-compile", str(src), timeout=900)
        sd.run("ln", "-sf", "/opt/maglevd/bin/maglevd", "/usr/local/bin/maglevd")
        r = sd.run("sh", str(src / "scripts" / "install_service.sh"))
        assert "daemon-reload done" in r.stdout, r.stdout + r.stderr
        base = yaml.safe_load(open(src / "configs" / "default.yaml"))
        base["loop"] = {"rate_hz": 10000.0}
        base["telemetry"] = {"endpoint": "tcp://127.0.0.1:0"}
        sd.base_config = base
        yield sd
    finally:
        sd.poweroff()
        shutil.rmtree(d, ignore_errors=True)


def _config(sd, events=(), fresh=True):
    """The installed config, with these scenario events; fresh: the unit's start-rate
    counter cleared too (StartLimitBurst=3 in 60 s counts every start)."""
    cfg = dict(sd.base_config, sim={"events": list(events)})
    sd.write(CONFIG, yaml.safe_dump(cfg))
    if fresh:
        sd.run("systemctl", "reset-failed", "maglevd", check=False)


def test_the_installed_unit_runs_levitating_and_stops_with_its_log_complete(installed):
    sd = installed
    _config(sd)
    sd.run("systemctl", "start", "maglevd", timeout=300)          # Type=notify: returns at READY=1
    st = sd.status()
    assert st and st["state"] == "running" and st["fault"] is None, st        # active only once armed
    show = sd.show("ActiveState", "StatusText", "NRestarts")
    assert show["ActiveState"] == "active" and "running at 10000 Hz" in show["StatusText"], show
    assert "running at 10000 Hz" in sd.run("systemctl", "status", "maglevd", "--no-pager", check=False).stdout
    time.sleep(2.0)
    st = sd.status()
    assert st["state"] == "running", (st, sd.journal()[-3000:])    # levitating: no fault (else: which, and why)
    sd.run("systemctl", "stop", "maglevd", timeout=60)
    state = sd.show("ActiveState", "Result", "ExecMainStatus")
    assert state["ActiveState"] in ("inactive", "deactivating"), (state, sd.journal()[-3000:])  # else: why
    logs = sorted(p for p in (sd.d / "up_var" / "log" / "maglevd").glob("maglevd*.mcap"))
    assert logs, "no log in /var/log/maglevd"
    from maglevd.log.reader import Log
    with Log(str(logs[-1])) as log:                                  # complete: summary and footer written
        kinds = [e["kind"] for e in log.events()]
    assert "start" in kinds and "stop" in kinds
    journal = sd.journal()
    assert "maglevd: warming up" in journal and "maglevd: running" in journal


def test_a_faulted_loop_that_still_cycles_is_not_killed_and_resets(installed):
    sd = installed
    _config(sd, [{"t": 2.0, "kind": "sensor_dropout", "channel": 1, "value": 0.0, "duration": 1.0}])
    sd.run("systemctl", "start", "maglevd", timeout=300)
    try:
        sd.wait("the fault", lambda: (sd.status() or {}).get("state") == "fault", 30)
        time.sleep(5.0)                                              # > WatchdogSec=2
        show = sd.show("ActiveState", "NRestarts")
        assert show == {"ActiveState": "active", "NRestarts": "0"}, show
        # the carrier settles on its stop after the 0 V safe state: a reset is refused until
        # the readings show the cause gone, as an operator retrying would see
        sd.wait("an accepted reset", lambda: sd.run("/usr/local/bin/maglevd", "reset", "--runtime-dir",
                                                     "/run/maglevd", check=False).returncode == 0, 20)
        assert sd.status()["state"] == "running"
    finally:
        sd.run("systemctl", "stop", "maglevd", timeout=60, check=False)


def test_a_stalled_loop_is_killed_by_the_watchdog_and_restarted_levitating(installed):
    sd = installed
    _config(sd, [{"t": 3.0, "kind": "card_hang", "value": 6.0}])   # the card stops answering for 6 s
    sd.run("systemctl", "start", "maglevd", timeout=300)
    try:
        _config(sd, fresh=False)                                     # the restart reads a config without the hang
        sd.wait("the watchdog's restart", lambda: int(sd.show("NRestarts")["NRestarts"]) >= 1, 60)
        sd.wait("the restarted daemon", lambda: (sd.status() or {}).get("state") == "running", 120)
        assert "Watchdog timeout" in sd.run("journalctl", "--no-pager", "-u", "maglevd", check=False).stdout
        time.sleep(1.0)
        st = sd.status()
        assert st["fault"] is None, (st, sd.journal()[-3000:])     # which fault, the loop's lateness, and why
    finally:
        sd.run("systemctl", "stop", "maglevd", timeout=60, check=False)
