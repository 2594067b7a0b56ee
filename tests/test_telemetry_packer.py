"""The GIL-free telemetry path: the msgpack template, and the kernel sending on a real PUB socket."""
import os
import threading
import time

import msgpack
import numpy as np
import pytest
import zmq

from hal.rt_clock import timespec
from maglevd.config.loader import defaults
from maglevd.net import zmq_nogil
from maglevd.net.sample_packer import SampleTemplate, pack_sample, publish_samples
from maglevd.net.telemetry import TelemetryPublisher
from maglevd.rt.shared import CYCLES, new_status
from maglevd.rt.wiring import make_loop
from tests.conftest import free_port


@pytest.fixture(scope="module")
def loop():
    return make_loop(defaults(), None, live_switch=True)


def rows(loop, n, seed=0):
    rng = np.random.default_rng(seed)
    ring = rng.normal(size=(n, loop.layout.width))
    banks = sorted(loop.state_offsets())
    for k in range(n):
        ring[k, 0] = k / 20000.0
        ring[k, 1] = k
        ring[k, loop.layout.ctrl.start] = banks[k % len(banks)]
    return ring


def python_payload(loop, row):
    """What the Python path sends for this row (TelemetryPublisher._sample, unbound)."""
    class P:
        layout, controller_offsets, dac_lsb = loop.layout, loop.state_offsets(), 0.0048828125
    return TelemetryPublisher._sample(P, row)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_packed_template_unpacks_to_the_python_payload(loop, compiled):
    tpl = SampleTemplate(loop.layout, 0.0048828125, loop.state_offsets())
    pack = pack_sample if compiled else pack_sample.py_func
    for row in rows(loop, 8):
        pack(row, tpl.msg, tpl.at, tpl.cols, tpl.bank_offsets, tpl.dac_lsb_v, tpl.scratch)
        got = msgpack.unpackb(tpl.msg.tobytes())
        want = python_payload(loop, row)
        assert got == want
        assert isinstance(got["seq"], int) and got["seq"] == int(row[1])


def test_an_unknown_bank_sends_zero_ref_and_command(loop):
    tpl = SampleTemplate(loop.layout, 1.0, loop.state_offsets())
    row = rows(loop, 1)[0]
    row[loop.layout.ctrl.start] = 99
    pack_sample(row, tpl.msg, tpl.at, tpl.cols, tpl.bank_offsets, tpl.dac_lsb_v, tpl.scratch)
    got = msgpack.unpackb(tpl.msg.tobytes())
    assert set(got["ref"].values()) == {0.0} and set(got["i_cmd"].values()) == {0.0}


def test_the_kernel_sends_every_step_th_row_on_a_real_socket(loop, tmp_path):
    assert zmq_nogil.load() is not None, "pyzmq's libzmq not found in /proc/self/maps"
    endpoint = f"ipc://{tmp_path}/tel.sock"
    ctx = zmq.Context()
    pub, sub = ctx.socket(zmq.PUB), ctx.socket(zmq.SUB)
    pub.bind(endpoint)
    sub.setsockopt(zmq.SUBSCRIBE, b"maglev/sample")
    sub.setsockopt(zmq.RCVTIMEO, 2000)
    sub.connect(endpoint)
    time.sleep(0.3)                                   # the subscription reaches the PUB
    ring = rows(loop, 256)
    status = new_status()
    wake_fd = os.eventfd(0, os.EFD_NONBLOCK)
    tpl = SampleTemplate(loop.layout, 0.0048828125, loop.state_offsets())
    topic = np.frombuffer(b"maglev/sample", dtype=np.uint8).copy()
    halt, counts = np.zeros(1, dtype=np.int64), np.zeros(2, dtype=np.int64)
    out = {}

    def publisher():
        out["next"] = publish_samples(ring, status, wake_fd, pub.underlying, topic, tpl.msg, tpl.at, tpl.cols,
                                      tpl.bank_offsets, tpl.dac_lsb_v, tpl.scratch, 0, 4,
                                      time.monotonic_ns() + 5_000_000_000, halt, counts,
                                      np.zeros(2, dtype=np.int32), np.zeros(1, dtype=np.int64), timespec())
    th = threading.Thread(target=publisher)
    th.start()
    status[CYCLES] = 40
    os.eventfd_write(wake_fd, 1)
    got = [msgpack.unpackb(sub.recv_multipart()[1]) for _ in range(10)]
    t0 = time.monotonic()
    halt[0] = 1
    os.eventfd_write(wake_fd, 1)
    th.join(2.0)
    assert not th.is_alive() and time.monotonic() - t0 < 0.5, "halt did not wake the kernel"
    assert [g["seq"] for g in got] == list(range(0, 40, 4))
    assert got[3] == python_payload(loop, ring[12])
    assert counts[0] == 10 and out["next"] == 40
    os.close(wake_fd)
    pub.close(0)
    sub.close(0)
    ctx.term()


@pytest.mark.parametrize("native", [True, False])
def test_stop_after_the_thread_already_saw_the_halt_closes_the_eventfd_once(loop, native):
    """The publisher runs at SCHED_FIFO and can see the halt and return before
    stop() writes its wake-up: stop must neither fail then (EBADF) nor leave the
    fd open, and the fd must stay open while the thread may still poll it."""
    cfg = defaults()
    cfg["telemetry"]["endpoint"] = f"tcp://127.0.0.1:{free_port()}"
    ctx = zmq.Context()
    ring = np.zeros((64, loop.layout.width))
    pub = TelemetryPublisher(ctx, cfg, ring, loop.layout, new_status(), 20000.0, loop.state_offsets(), lambda: {})
    pub.native = native and pub.native
    fd = pub.wake_fd
    pub.start()
    time.sleep(0.05)
    pub._halt.set()                  # the ordering that raced: the thread returns first
    pub._halt_flag[0] = 1
    pub.join(2)
    assert not pub.is_alive()
    os.fstat(fd)                     # still open: only its owner closes it
    pub.stop()
    with pytest.raises(OSError):
        os.fstat(fd)
    pub.stop()                       # twice is harmless
    ctx.term()
