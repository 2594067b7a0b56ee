"""`maglevd watch`: rendering (pure) and the SUB loop against a real loopback PUB socket."""
import argparse
import io
import os
import re
import threading
import time

import msgpack
import pytest
import zmq

from hal.stage_names import COIL_NAMES as COILS
from hal.stage_names import DOF_NAMES as DOFS
from maglevd.tools import watch
from maglevd.tools.watch import render, run_watch

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")

POSE = {"X": 12.345e-6, "theta": -3.21e-5, "Z": 1.5e-6, "phi": 4.0e-6, "psi": -7.5e-6}
REF = {d: 0.0 for d in DOFS}
I = {"I1": 0.123, "I2": -0.456, "IA": 1.25, "IC": 2.5, "ID": -2.5}
I_CMD = {"I1": 0.125, "I2": -0.45, "IA": 1.3, "IC": 2.4, "ID": -2.6}
DAC = {"I1": 1.23, "I2": -9.0, "IA": 4.5, "IC": 9.0, "ID": -0.5}


def sample_msg(seq=0, t=0.0):
    return {"timestamp": t, "seq": seq, "pose": dict(POSE), "ref": dict(REF),
            "error": {d: POSE[d] - REF[d] for d in DOFS}, "i": dict(I), "i_cmd": dict(I_CMD),
            "dac_v": dict(DAC), "timing": {"lateness_us": 2.5, "exec_us": 11.0}}


def status_msg(t=0.0, state="running", controller="adaptive"):
    return {"timestamp": t, "state": state, "controller": controller, "rate_hz": 20000.0,
            "cycles": 123456, "overruns": 3, "dropped_log": 0, "dropped_telemetry": 1,
            "lateness_us": {"p50": 1.5, "p99": 4.25, "p999": 8.0, "max": 17.0},
            "exec_us": {"p50": 10.5, "p99": 12.0, "p999": 14.0, "max": 30.0}}


def snapshot(**kw):
    snap = {"endpoint": "tcp://127.0.0.1:9872", "wall_time": 0.0, "sample": sample_msg(seq=4000, t=0.2),
            "status": status_msg(), "rx_rate_hz": 999.5, "samples": 200, "statuses": 1, "bad": 0,
            "seq_gaps": 0, "seq_resets": 0, "age_s": 0.05, "sample_age_s": 0.05, "status_age_s": 0.3,
            "ever_received": True, "stale": False, "color": True}
    snap.update(kw)
    return snap


class Publisher:
    """A PUB socket on a random loopback port, publishing samples (~500 Hz) and status (~20 Hz)."""

    def __init__(self, state="running", controller="adaptive"):
        self.state, self.controller = state, controller
        self.ready = threading.Event()
        self.stop = threading.Event()
        self.endpoint = None
        self.error = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self.thread.start()
        assert self.ready.wait(5), "publisher did not start"
        if self.error:
            raise self.error
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)

    def _run(self):
        ctx = zmq.Context()
        sock = ctx.socket(zmq.PUB)
        sock.setsockopt(zmq.LINGER, 0)
        try:
            sock.bind("tcp://127.0.0.1:*")
            self.endpoint = sock.getsockopt_string(zmq.LAST_ENDPOINT)
        except zmq.ZMQError as e:
            self.error = e
            self.ready.set()
            sock.close()
            ctx.term()
            return
        self.ready.set()
        seq, t0 = 0, time.monotonic()
        try:
            while not self.stop.is_set():
                t = time.monotonic() - t0
                sock.send_multipart([watch.TOPIC_SAMPLE, msgpack.packb(sample_msg(seq, t))])
                if seq % 25 == 0:
                    sock.send_multipart([watch.TOPIC_STATUS, msgpack.packb(status_msg(t, self.state,
                                                                                      self.controller))])
                seq += 1
                time.sleep(0.002)
        finally:
            sock.close()
            ctx.term()


def unused_endpoint():
    ctx = zmq.Context()
    sock = ctx.socket(zmq.PUB)
    sock.setsockopt(zmq.LINGER, 0)
    sock.bind("tcp://127.0.0.1:*")
    endpoint = sock.getsockopt_string(zmq.LAST_ENDPOINT)
    sock.close()
    ctx.term()
    return endpoint


# ---------------------------------------------------------------------------- the real loop

def test_once_against_a_live_publisher():
    with Publisher(state="running", controller="adaptive") as pub:
        out = io.StringIO()
        t0 = time.monotonic()
        rc = run_watch(pub.endpoint, once=True, stream=out)
        elapsed = time.monotonic() - t0
    text = out.getvalue()
    assert rc == 0, text
    assert elapsed < 5.0
    assert "\x1b" not in text                       # StringIO is not a terminal: plain text
    assert len(text.strip().splitlines()) == 1      # one snapshot line
    assert "state=running" in text
    assert "ctrl=adaptive" in text
    assert "X=+12.345" in text                      # pose X in µm
    assert "theta=-32.100" in text                  # pose theta in µrad
    assert "CLAMP=I2,IC" in text


def test_no_publisher_once_returns_1_within_timeout():
    endpoint = unused_endpoint()
    out = io.StringIO()
    t0 = time.monotonic()
    rc = run_watch(endpoint, once=True, stream=out, timeout_s=0.5)
    elapsed = time.monotonic() - t0
    assert rc == 1
    assert 0.4 < elapsed < 3.0
    assert f"no telemetry from {endpoint} (is maglevd running?)" in out.getvalue()


def test_default_timeout_is_5_s():
    import inspect
    assert inspect.signature(run_watch).parameters["timeout_s"].default == 5.0


def test_duration_prints_one_line_per_redraw():
    with Publisher() as pub:
        out = io.StringIO()
        rc = run_watch(pub.endpoint, duration_s=1.0, stream=out, refresh_hz=5)
    lines = out.getvalue().splitlines()
    assert rc == 0
    assert 3 <= len(lines) <= 8                      # ~5 Hz for 1 s, plus the final line
    assert any("state=running" in line for line in lines)
    assert all("\x1b" not in line for line in lines)


HIDE_CURSOR, SHOW_CURSOR = "\x1b[?25l", "\x1b[?25h"


class FakeTTY(io.StringIO):
    """A 'terminal' whose user presses Ctrl-C during the first redraw."""

    def __init__(self, interrupt_at=2):
        super().__init__()
        self.writes = 0
        self.interrupt_at = interrupt_at

    def isatty(self):
        return True

    def write(self, s):
        self.writes += 1
        if self.writes == self.interrupt_at:         # 1: hide cursor, 2: first frame
            raise KeyboardInterrupt
        return super().write(s)


def test_ctrl_c_returns_0_and_restores_the_cursor():
    out = FakeTTY()
    rc = run_watch(unused_endpoint(), stream=out)
    assert rc == 0
    text = out.getvalue()
    assert text.startswith(HIDE_CURSOR)              # rich's Live hides the cursor ...
    assert SHOW_CURSOR in text
    assert text.rindex(SHOW_CURSOR) > text.index(HIDE_CURSOR)   # ... and shows it again on exit


def test_q_quits_the_live_view():
    read_fd, write_fd = os.pipe()
    try:
        out = FakeTTY(interrupt_at=0)
        done = []
        t = threading.Thread(target=lambda: done.append(run_watch(unused_endpoint(), stream=out, keys_fd=read_fd)))
        t0 = time.monotonic()
        t.start()
        time.sleep(0.3)
        assert t.is_alive()                          # runs until told to stop
        os.write(write_fd, b"xq")
        t.join(3)
        assert not t.is_alive() and done == [0]
        assert time.monotonic() - t0 < 2.0
    finally:
        os.close(read_fd)
        os.close(write_fd)
    text = ANSI.sub("", out.getvalue())
    assert "maglevd watch" in text and "waiting for telemetry" in text
    assert out.getvalue().rindex(SHOW_CURSOR) > out.getvalue().index(HIDE_CURSOR)


def test_quit_key_reads_a_pipe_without_blocking():
    read_fd, write_fd = os.pipe()
    keys = watch.QuitKey(read_fd)                    # not a terminal: no cbreak, just reads
    try:
        assert not keys.pressed()                    # nothing typed: returns at once
        os.write(write_fd, b"abc")
        assert not keys.pressed()
        os.write(write_fd, b"Q")
        assert keys.pressed()
        os.close(write_fd)
        write_fd = None
        assert not keys.pressed() and keys.eof       # end of input is not a quit
    finally:
        keys.close()
        os.close(read_fd)
        if write_fd is not None:
            os.close(write_fd)


def test_quit_key_restores_the_terminal():
    pty = pytest.importorskip("pty")
    termios = pytest.importorskip("termios")
    master, slave = pty.openpty()
    try:
        before = termios.tcgetattr(slave)
        keys = watch.QuitKey(slave)
        assert not termios.tcgetattr(slave)[3] & termios.ICANON      # cbreak: keys without Enter
        os.write(master, b"q")
        assert keys.pressed()
        keys.close()
        assert termios.tcgetattr(slave) == before
    finally:
        os.close(master)
        os.close(slave)


def test_bad_endpoint_is_exit_2(capsys):
    assert run_watch("not-an-endpoint", once=True, stream=io.StringIO(), timeout_s=0.2) == 2
    assert "cannot connect" in capsys.readouterr().err


# ---------------------------------------------------------------------------- pure rendering

def test_render_tty_frame():
    width = 100
    frame = render(snapshot(), width, tty=True)
    plain = ANSI.sub("", frame)
    assert "\x1b[" in frame                          # colour on a terminal
    lines = plain.splitlines()
    assert len(lines) > 15
    assert all(len(line) <= width for line in lines)
    assert "RUNNING" in plain and "adaptive" in plain and "20000 Hz" in plain
    assert "999.5 samples/s" in plain
    x_row = next(line for line in lines if line.startswith("X "))
    assert "+12.345 µm" in x_row and "#" in x_row
    theta_row = next(line for line in lines if line.startswith("theta"))
    assert "-32.100 µrad" in theta_row
    for coil in COILS:
        assert any(line.startswith(coil) for line in lines)
    i2 = next(line for line in lines if line.startswith("I2"))
    ic = next(line for line in lines if line.startswith("IC"))
    i1 = next(line for line in lines if line.startswith("I1"))
    assert "CLAMP-" in i2 and "CLAMP+" in ic and "CLAMP" not in i1
    assert "-0.456" in i2 and "-0.450" in i2 and "-9.00" in i2
    assert "p99 4.2" in plain and "p99.9 8.0" in plain and "max 17.0" in plain
    assert "overruns 3" in plain and "dropped telemetry 1" in plain


def test_render_tty_narrow_and_no_colour():
    frame = render(snapshot(color=False), 40, tty=True)
    assert "\x1b" not in frame
    assert all(len(line) <= 40 for line in frame.splitlines())


def test_render_plain_line():
    line = render(snapshot(), 100, tty=False)
    assert "\x1b" not in line and "\n" not in line
    assert "state=running" in line and "ctrl=adaptive" in line and "rate=20000Hz" in line
    assert "X=+12.345" in line and "theta=-32.100" in line
    assert "I1=+0.123" in line and "CLAMP=I2,IC" in line
    assert "lat_us(p50/p99/max)=1.5/4.2/17.0" in line
    assert "overruns=3" in line and "drop_tel=1" in line


@pytest.mark.parametrize("tty", [True, False])
def test_render_stale(tty):
    snap = snapshot(stale=True, age_s=3.25)
    text = ANSI.sub("", render(snap, 120, tty))
    assert "no telemetry from tcp://127.0.0.1:9872 (is maglevd running?)" in text
    assert "last message 3.2 s ago" in text


@pytest.mark.parametrize("tty", [True, False])
def test_render_nothing_received_yet(tty):
    snap = snapshot(sample=None, status=None, ever_received=False, stale=False, age_s=0.5, rx_rate_hz=None)
    text = render(snap, 80, tty)
    assert "waiting for telemetry from tcp://127.0.0.1:9872" in text
    snap.update(stale=True, age_s=2.5)
    text = ANSI.sub("", render(snap, 80, tty))
    assert "no telemetry from tcp://127.0.0.1:9872 (is maglevd running?)" in text
    assert "last message" not in text


@pytest.mark.parametrize("tty", [True, False])
def test_render_tolerates_missing_fields(tty):
    snap = snapshot(sample={"seq": 1, "pose": {"X": float("nan")}}, status={"state": "fault"})
    text = ANSI.sub("", render(snap, 100, tty))
    assert ("FAULT" if tty else "state=fault") in text


def test_clamp_v_comes_from_the_snapshot():
    snap = snapshot(clamp_v=4.5)                     # IA at +4.5 V is at a 4.5 V clamp
    assert "CLAMP=I2,IA,IC" in render(snap, 100, tty=False)
    frame = ANSI.sub("", render(snap, 100, tty=True))
    assert "±4.5 V clamp" in frame
    assert "CLAMP+" in next(line for line in frame.splitlines() if line.startswith("IA"))
    assert watch.WatchState("tcp://x", now=0.0, clamp_v=4.5).snapshot(now=0.0)["clamp_v"] == 4.5


def test_options_are_defined_once():
    parser = watch.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--telemetry", "tcp://h:1", "--duration", "2", "--once", "--refresh", "4",
                              "--timeout", "0.5"])
    assert (args.telemetry, args.duration, args.once, args.refresh, args.timeout) == ("tcp://h:1", 2.0, True, 4.0, 0.5)
    defaults = parser.parse_args([])
    assert defaults.telemetry is None and defaults.refresh is None and defaults.timeout == 5.0
    for bad in (["--refresh", "11"], ["--refresh", "0"], ["--duration", "-1"], ["--timeout", "nan"]):
        with pytest.raises(SystemExit):
            parser.parse_args(bad)


def test_main_from_args_passes_the_options(monkeypatch):
    seen = {}
    monkeypatch.setattr(watch, "run_watch", lambda endpoint, **kw: seen.update(kw, endpoint=endpoint) or 0)
    parser = watch.add_arguments(argparse.ArgumentParser())
    assert watch.main_from_args(parser.parse_args(["--once", "--timeout", "1"]), "tcp://daemon:9", clamp_v=4.0) == 0
    assert seen == {"endpoint": "tcp://daemon:9", "duration_s": None, "once": True, "timeout_s": 1.0,
                    "refresh_hz": None, "clamp_v": 4.0}
    watch.main_from_args(parser.parse_args(["--telemetry", "tcp://mine:1"]), "tcp://daemon:9")
    assert seen["endpoint"] == "tcp://mine:1" and seen["clamp_v"] == 9.0
    watch.main_from_args(parser.parse_args([]))
    assert seen["endpoint"] == watch.DEFAULT_ENDPOINT


def test_bar():
    assert watch._bar(0.0, 10.0, 11) == "[·····|·····]"
    assert watch._bar(6.0, 10.0, 11) == "[·····|###··]"
    assert watch._bar(-20.0, 10.0, 11) == "[<####|·····]"
    assert watch._bar(None, 10.0, 11) == "[·····?·····]"


# ---------------------------------------------------------------------------- bookkeeping

def test_state_counts_seq_gaps_and_rate():
    st = watch.WatchState("tcp://x", now=0.0)
    for k, seq in enumerate([0, 20, 40, 100, 120]):        # 40 -> 100 misses 60 and 80
        st.ingest(watch.TOPIC_SAMPLE, msgpack.packb(sample_msg(seq)), now=0.1 * k)
    st.ingest(watch.TOPIC_STATUS, msgpack.packb(status_msg()), now=0.45)
    st.ingest(watch.TOPIC_SAMPLE, b"\xc1 not msgpack", now=0.46)
    assert st.samples == 5 and st.statuses == 1 and st.bad == 1
    assert st.seq_gaps == 2
    assert st.complete
    snap = st.snapshot(now=0.5, wall_time=0.0)
    assert snap["rx_rate_hz"] == pytest.approx(5 / 0.5)
    assert not snap["stale"]
    assert st.snapshot(now=2.5)["stale"]
