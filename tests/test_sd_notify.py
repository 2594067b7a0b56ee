"""maglevd.daemon.sd_notify against real unix datagram sockets standing in for systemd."""
import os
import shutil
import socket
import tempfile
import threading
import time
import uuid

import pytest

from maglevd.daemon.sd_notify import Notifier, WatchdogPinger, watchdog_interval_s

WAIT_S = 5.0    # generous upper bound for anything that should happen "soon"


def _recv(sock, timeout=WAIT_S):
    sock.settimeout(timeout)
    return sock.recv(4096)


def _assert_silent(sock, timeout=0.05):
    sock.settimeout(timeout)
    with pytest.raises(socket.timeout):
        sock.recv(4096)


@pytest.fixture
def short_dir(tmp_path):
    """tmp_path, or a short /tmp dir if tmp_path would overflow sun_path (108 bytes)."""
    if len(str(tmp_path / "notify.sock")) < 100:
        yield tmp_path
        return
    d = tempfile.mkdtemp(prefix="sdn", dir="/tmp")
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def systemd_path(short_dir, monkeypatch):
    """A bound datagram socket at a filesystem path, advertised in NOTIFY_SOCKET."""
    path = os.path.join(str(short_dir), "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    monkeypatch.delenv("WATCHDOG_USEC", raising=False)
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    yield sock, path
    sock.close()


@pytest.fixture
def systemd_abstract(monkeypatch):
    """A bound datagram socket in the abstract namespace, advertised as @name."""
    name = f"maglevd-test-{os.getpid()}-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    monkeypatch.setenv("NOTIFY_SOCKET", "@" + name)
    yield sock
    sock.close()


def test_path_socket_exact_datagrams(systemd_path):
    sock, path = systemd_path
    with Notifier() as n:
        assert n.enabled and n.address == path
        assert n.ready() is True
        assert _recv(sock) == b"READY=1\n"
        assert n.ready("controlling at 20 kHz", mainpid=4242)
        assert _recv(sock) == b"READY=1\nSTATUS=controlling at 20 kHz\nMAINPID=4242\n"
        assert n.status("settling")
        assert _recv(sock) == b"STATUS=settling\n"
        assert n.watchdog()
        assert _recv(sock) == b"WATCHDOG=1\n"
        assert n.stopping()
        assert _recv(sock) == b"STOPPING=1\n"
        assert n.errors == 0
    assert not n.enabled
    assert n.watchdog() is False      # closed: no-op, no error
    assert n.errors == 0
    _assert_silent(sock)


def test_abstract_socket(systemd_abstract):
    sock = systemd_abstract
    n = Notifier()
    assert n.enabled and n.address.startswith("\0")
    assert n.ready("up")
    assert _recv(sock) == b"READY=1\nSTATUS=up\n"
    assert n.watchdog()
    assert _recv(sock) == b"WATCHDOG=1\n"
    n.close()
    n.close()       # idempotent


def test_generic_notify_formatting(systemd_path):
    sock, _ = systemd_path
    n = Notifier()
    assert n.notify(RELOADING=True, STATUS="line one\nline two", ERRNO=5, SKIPPED=None)
    assert _recv(sock) == b"RELOADING=1\nSTATUS=line one line two\nERRNO=5\n"
    assert n.notify() is False         # nothing to send
    assert n.notify(SKIPPED=None) is False
    with pytest.raises(ValueError):
        n.notify(**{"A=B": 1})
    _assert_silent(sock)
    n.close()


def test_disabled_when_unset(monkeypatch):
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    n = Notifier()
    assert not n.enabled
    assert n.address is None
    assert n.ready("x") is False
    assert n.stopping() is False
    assert n.watchdog() is False
    assert n.status("x") is False
    assert n.notify(FOO=1) is False
    assert n.errors == 0
    n.close()


@pytest.mark.parametrize("value", ["", "relative/path", "@", "vsock:2:1234"])
def test_disabled_for_unusable_address(value):
    n = Notifier({"NOTIFY_SOCKET": value})
    assert not n.enabled
    assert n.ready() is False and n.errors == 0


def test_explicit_environ_mapping(systemd_path, monkeypatch):
    sock, path = systemd_path
    monkeypatch.delenv("NOTIFY_SOCKET")
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert n.enabled
    assert n.watchdog_interval_s() == pytest.approx(1.0)
    assert n.status("from mapping")
    assert _recv(sock) == b"STATUS=from mapping\n"
    n.close()


def test_unset_environment(systemd_path, monkeypatch):
    sock, _ = systemd_path
    monkeypatch.setenv("WATCHDOG_USEC", "1000000")
    n = Notifier(unset_environment=True)
    assert "NOTIFY_SOCKET" not in os.environ and "WATCHDOG_USEC" not in os.environ
    assert n.watchdog_interval_s() == pytest.approx(0.5)
    assert n.ready()
    assert _recv(sock) == b"READY=1\n"
    n.close()


def test_watchdog_interval_parsing():
    pid = str(os.getpid())
    assert watchdog_interval_s({}) is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "2000000"}) == pytest.approx(1.0)
    assert watchdog_interval_s({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": pid}) == pytest.approx(1.0)
    assert watchdog_interval_s({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": str(os.getpid() + 1)}) is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "junk"}) is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "500"}) == pytest.approx(250e-6)
    for bad in ("", "0", "-5", "abc", "1.5"):
        assert watchdog_interval_s({"WATCHDOG_USEC": bad}) is None


def test_watchdog_interval_from_os_environ(monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "3000000")
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    assert watchdog_interval_s() == pytest.approx(1.5)
    monkeypatch.setenv("WATCHDOG_PID", "1" if os.getpid() != 1 else "2")
    assert watchdog_interval_s() is None
    monkeypatch.delenv("WATCHDOG_USEC")
    assert watchdog_interval_s() is None


def _drain(sock):
    sock.settimeout(0)
    try:
        while True:
            sock.recv(4096)
    except (BlockingIOError, socket.timeout):
        pass


def test_pinger_pings_only_while_fresh(systemd_path):
    sock, _ = systemd_path
    n = Notifier()
    fresh = threading.Event()
    fresh.set()
    pinger = WatchdogPinger(n, 0.02, fresh.is_set)
    assert pinger.daemon
    pinger.start()
    try:
        # Fresh: several WATCHDOG=1 datagrams arrive.
        got = 0
        deadline = time.monotonic() + WAIT_S
        while got < 3 and time.monotonic() < deadline:
            try:
                assert _recv(sock, timeout=0.5) == b"WATCHDOG=1\n"
                got += 1
            except socket.timeout:
                pass
        assert got >= 3

        # Stalled: wait until the pinger has withheld a ping, then a few more
        # checks; nothing may arrive in that window.
        fresh.clear()
        deadline = time.monotonic() + WAIT_S
        while pinger.pings_withheld < 1 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert pinger.pings_withheld >= 1
        _drain(sock)          # a ping already in flight when the flag dropped
        withheld = pinger.pings_withheld
        sent = pinger.pings_sent
        deadline = time.monotonic() + WAIT_S
        while pinger.pings_withheld < withheld + 3 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert pinger.pings_withheld >= withheld + 3
        assert pinger.pings_sent == sent
        _assert_silent(sock)

        # Recovered: pings resume.
        fresh.set()
        assert _recv(sock) == b"WATCHDOG=1\n"
    finally:
        pinger.stop()
    assert not pinger.is_alive()
    assert pinger.pings_sent >= 4
    assert pinger.pings_failed == 0 and n.errors == 0
    n.close()


def test_pinger_check_that_raises_withholds(systemd_path):
    sock, _ = systemd_path
    n = Notifier()

    def broken():
        raise RuntimeError("heartbeat unreadable")

    pinger = WatchdogPinger(n, 0.02, broken)
    pinger.start()
    try:
        deadline = time.monotonic() + WAIT_S
        while pinger.pings_withheld < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert pinger.pings_withheld >= 2
    finally:
        pinger.stop()
    assert pinger.pings_sent == 0
    assert isinstance(pinger.last_check_error, RuntimeError)
    _assert_silent(sock)
    n.close()


def test_pinger_stop_is_prompt_with_long_interval(systemd_path):
    n = Notifier()
    pinger = WatchdogPinger(n, 3600.0, lambda: True)
    pinger.start()
    t0 = time.monotonic()
    pinger.stop()
    assert not pinger.is_alive()
    assert time.monotonic() - t0 < WAIT_S      # not an hour
    assert pinger.pings_sent == 0
    pinger.stop()    # twice is fine
    n.close()


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), "1"])
def test_pinger_rejects_bad_interval(bad):
    with pytest.raises(ValueError):
        WatchdogPinger(Notifier({}), bad, lambda: True)


def test_removed_socket_does_not_raise(systemd_path):
    sock, path = systemd_path
    n = Notifier()
    assert n.ready()
    assert _recv(sock) == b"READY=1\n"
    sock.close()
    os.unlink(path)
    assert n.watchdog() is False
    assert n.status("anyone there?") is False
    assert n.stopping() is False
    assert n.errors == 3
    assert isinstance(n.last_error, OSError)
    n.close()


def test_pinger_survives_removed_socket(systemd_path):
    sock, path = systemd_path
    n = Notifier()
    sock.close()
    os.unlink(path)
    pinger = WatchdogPinger(n, 0.02, lambda: True)
    pinger.start()
    try:
        deadline = time.monotonic() + WAIT_S
        while pinger.pings_failed < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert pinger.pings_failed >= 2
        assert pinger.is_alive()
    finally:
        pinger.stop()
    assert pinger.pings_sent == 0
    assert n.errors >= 2


def test_close_while_pinging_is_safe(systemd_path):
    sock, _ = systemd_path
    n = Notifier()
    pinger = WatchdogPinger(n, 0.001, lambda: True)
    pinger.start()
    try:
        assert _recv(sock) == b"WATCHDOG=1\n"
        n.close()
        deadline = time.monotonic() + WAIT_S
        while pinger.pings_failed < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert pinger.pings_failed >= 2       # closed notifier: watchdog() is a no-op
        assert pinger.is_alive()
    finally:
        pinger.stop()
    assert n.errors == 0
