"""The control client against real sockets: a ZeroMQ REP on an ipc:// path answers;
a missing socket file, or one nothing accepts on, is told at once, not after the
request's whole timeout."""
import os
import socket
import threading

import msgpack
import pytest
import zmq

from maglevd.net.control_client import DaemonUnreachable, nobody_listens, request
from tests.conftest import maglevd


def test_a_listening_endpoint_answers(tmp_path):
    endpoint = f"ipc://{tmp_path}/control.sock"
    rep = zmq.Context.instance().socket(zmq.REP)
    rep.bind(endpoint)
    try:
        def serve():
            rep.send(msgpack.packb({"ok": True, "echo": msgpack.unpackb(rep.recv())}))
        t = threading.Thread(target=serve)
        t.start()
        assert nobody_listens(endpoint) is None
        assert request(endpoint, {"cmd": "ping"}, 5.0) == {"ok": True, "echo": {"cmd": "ping"}}
        t.join(5)
    finally:
        rep.close(0)


def test_a_missing_or_dead_socket_is_unreachable_naming_the_file(tmp_path):
    path = tmp_path / "control.sock"
    with pytest.raises(DaemonUnreachable, match=f"{path} does not exist"):
        request(f"ipc://{path}", {"cmd": "status"}, 30.0)
    dead = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    dead.bind(str(path))                      # the file of a daemon that was killed: nothing accepts
    dead.close()
    assert os.path.exists(path)
    with pytest.raises(DaemonUnreachable, match="nothing accepts on"):
        request(f"ipc://{path}", {"cmd": "status"}, 30.0)
    assert nobody_listens("tcp://127.0.0.1:1") is None          # tcp: only the request can tell


def test_status_without_a_daemon_says_so_and_exits_1(tmp_path):
    env = dict(os.environ, MAGLEVD_RUNTIME_DIR=str(tmp_path / "run"))
    r = maglevd("status", env=env, timeout=20)
    assert r.returncode == 1
    assert "control.sock does not exist (is it running?)" in r.stderr, r.stderr


def test_a_live_gains_change_gets_the_checks_across_keys_a_config_file_gets():
    """ControlApi.set_gains: a deceleration that leaves the kinematic PID's Z ramp
    (accelerating over its first 20 %) more than its whole time is refused with the
    config's own message, before anything reaches the loop (no daemon here: a
    refused change never touches its arrays)."""
    from types import SimpleNamespace

    from maglevd.config.loader import load
    from maglevd.daemon.control_api import ControlApi
    api = ControlApi(SimpleNamespace(config=load(None, ["controller.type=pid"]), pid=0))
    r = api.set_gains({"controller.reference_deceleration": 0.9})
    assert r["ok"] is False
    assert r["error"].startswith("set_gains: controller.reference_acceleration.Z (null: the pid_kinematic"), r
    assert api.d.config["controller"]["reference_deceleration"] == 0.6        # unchanged
