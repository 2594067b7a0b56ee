import os
import socket
import subprocess
import sys

import numpy as np
import pytest
import yaml

from hal.backends import make_card
from maglevd.config.loader import defaults
from maglevd.rt.wiring import make_loop

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_rows(config, n_samples, first_seq=0, loop=None):
    """Run the lockstep cycle for n samples; returns (rows, loop)."""
    if loop is None:
        card = make_card(config)
        card.open()
        loop = make_loop(config, card)
    rows = np.zeros((n_samples, loop.layout.width))
    loop.entry.run_lockstep(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, loop.rate_hz, first_seq, rows)
    return rows, loop


def maglevd(*args, timeout=120, **kw):
    """Run the real CLI in a subprocess."""
    return subprocess.run([sys.executable, "-m", "maglevd.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kw.pop("cwd", REPO), **kw)


@pytest.fixture
def config():
    return defaults()


DAEMON_RATE = 10000.0


def free_port():
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def daemon_env(tmp_path):
    rdir = tmp_path / "run"
    port = free_port()
    cfg = {
        "loop": {"rate_hz": DAEMON_RATE},
        "controller": {"type": "pid"},
        "daemon": {"overrun_policy": "catch_up", "fault_after_overruns": 10_000_000},
        # a shared VM can stall any thread for ~10 ms; these tests are about the daemon's
        # interfaces, so a lost carrier must not stop them (tests/test_faults.py covers faults)
        "safety": {"enabled": False},
        "telemetry": {"endpoint": f"tcp://127.0.0.1:{port}"},
    }
    path = tmp_path / "daemon.yaml"
    path.write_text(yaml.safe_dump(cfg))
    env = dict(os.environ, MAGLEVD_RUNTIME_DIR=str(rdir), MAGLEVD_HOST_DIR=str(tmp_path / "host"), PYTHONPATH=REPO)
    env.pop("NOTIFY_SOCKET", None)
    return {"config": str(path), "env": env, "rdir": rdir, "telemetry": f"tcp://127.0.0.1:{port}",
            "control": f"ipc://{rdir}/control.sock", "log": str(tmp_path / "daemon.mcap"), "tmp": tmp_path}


def cli(env, *args, timeout=180):
    return subprocess.run([sys.executable, "-m", "maglevd.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env["env"], cwd=REPO)
