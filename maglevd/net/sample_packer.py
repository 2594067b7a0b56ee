"""The maglev/sample message packed and sent without Python: a msgpack template.

``SampleTemplate`` packs ``telemetry.sample_payload`` once with a sentinel in
every value and records where each value's 8 bytes sit; every value is a
msgpack float64 (0xcb) except ``seq``, a uint64 (0xcf), so the message has a
fixed size and the kernel only overwrites bytes.  ``pack_sample`` fills the
template from a ring row (same result through ``.py_func``: a subscriber
unpacks exactly the map ``sample_payload`` builds); ``publish_samples`` is the
publisher's GIL-free wait-pack-send loop.
"""
import struct

import msgpack
import numpy as np

from hal.kernel_jit import kernel_jit
from hal.rt_clock import monotonic_ns
from maglevd.controllers.layout import COMMON_STATE
from maglevd.net.zmq_nogil import POLLIN, ZMQ_DONTWAIT, ZMQ_SNDMORE, poll, read, zmq_send
from maglevd.rt.shared import CYCLES

S_REF, S_I_CMD = COMMON_STATE.offset("ref"), COMMON_STATE.offset("i_cmd")
N_VALUES = 2 + 6 * 5 + 2          # timestamp, seq, pose, ref, error, i, i_cmd, dac_v, lateness, exec
# counters the kernel keeps: sent, dropped
SENT, DROPPED = 0, 1


class SampleTemplate:
    """msg: uint8 template; at: int64[N_VALUES] byte offsets of the values;
    cols: int64 row offsets (pose, i, dac, ctrl, timing); bank_offsets: int64,
    controller bank -> offset of its state in ctrl (-1: none)."""

    def __init__(self, layout, dac_lsb_v, controller_offsets):
        from maglevd.net.telemetry import sample_payload
        sentinels = [-(7.0 + k) * 1e-300 for k in range(N_VALUES)]     # normal doubles found nowhere else
        s = iter(sentinels)
        vec = lambda: [next(s) for _ in range(5)]  # noqa: E731
        t, seq = next(s), next(s)
        pose, ref = vec(), vec()
        payload = sample_payload(t, 0, pose, ref, [0] * 5, [0] * 5, [0] * 5, 0.0, 0.0)
        payload["seq"] = seq
        payload["error"] = dict(zip(payload["error"], vec()))
        payload["i"], payload["i_cmd"], payload["dac_v"] = (dict(zip(payload[k], vec())) for k in ("i", "i_cmd",
                                                                                                   "dac_v"))
        payload["timing"] = dict(zip(payload["timing"], [next(s), next(s)]))
        raw = msgpack.packb(payload, use_single_float=False)
        at = []
        for v in sentinels:
            needle = b"\xcb" + struct.pack(">d", v)
            k = raw.find(needle)
            if k < 0 or raw.find(needle, k + 1) >= 0:
                raise RuntimeError("telemetry template: a sentinel is not unique")   # a packing change upstream
            at.append(k + 1)
        self.msg = np.frombuffer(raw, dtype=np.uint8).copy()
        self.msg[at[1] - 1] = 0xCF                # seq: uint64
        self.at = np.array(at, dtype=np.int64)
        self.cols = np.array([layout.pose.start, layout.i.start, layout.dac.start, layout.ctrl.start,
                              layout.timing.start], dtype=np.int64)
        n_banks = max(controller_offsets, default=-1) + 1
        self.bank_offsets = np.full(max(n_banks, 1), -1, dtype=np.int64)
        for bank, off in controller_offsets.items():
            self.bank_offsets[bank] = off
        self.dac_lsb_v = float(dac_lsb_v)
        self.scratch = np.zeros(1, dtype=np.float64)


@kernel_jit
def _put(msg, p, bits):
    for k in range(8):
        msg[p + k] = (bits >> np.uint64(56 - 8 * k)) & np.uint64(0xFF)


@kernel_jit
def _put_f64(msg, p, x, scratch):
    scratch[0] = x
    _put(msg, p, scratch.view(np.uint64)[0])


@kernel_jit
def pack_sample(row, msg, at, cols, bank_offsets, dac_lsb_v, scratch):
    """Fill the template msg from one ring row (the order of sample_payload)."""
    pose, i_col, dac, ctrl, timing = cols[0], cols[1], cols[2], cols[3], cols[4]
    bank = int(row[ctrl])
    off = bank_offsets[bank] if 0 <= bank < bank_offsets.size else -1
    _put_f64(msg, at[0], row[0], scratch)
    _put(msg, at[1], np.uint64(np.int64(row[1])))
    for k in range(5):
        ref = row[ctrl + off + S_REF + k] if off >= 0 else 0.0
        i_cmd = row[ctrl + off + S_I_CMD + k] if off >= 0 else 0.0
        _put_f64(msg, at[2 + k], row[pose + k], scratch)
        _put_f64(msg, at[7 + k], ref, scratch)
        _put_f64(msg, at[12 + k], row[pose + k] - ref, scratch)
        _put_f64(msg, at[17 + k], row[i_col + k], scratch)
        _put_f64(msg, at[22 + k], i_cmd, scratch)
        _put_f64(msg, at[27 + k], row[dac + k] * dac_lsb_v, scratch)
    _put_f64(msg, at[32], row[timing] * 1e-3, scratch)
    _put_f64(msg, at[33], row[timing + 1] * 1e-3, scratch)


@kernel_jit
def publish_samples(ring, status, wake_fd, sock, topic, msg, at, cols, bank_offsets, dac_lsb_v, scratch,
                    next_seq, step, until_ns, halt, counts, pollfd, buf8, ts):
    """Wait on the loop's eventfd, send every step-th new row on sock, until
    until_ns (monotonic) or halt[0]; returns the next sequence number to send
    (-1 on entry: start at the present).  A row overwritten while it was being
    packed is skipped, as the Python path does."""
    cap = ring.shape[0]
    while halt[0] == 0:
        now = monotonic_ns(ts)
        if now >= until_ns:
            break
        pollfd[0] = wake_fd
        pollfd[1] = POLLIN
        if poll(pollfd.ctypes.data, 1, np.int32(min((until_ns - now) // 1_000_000 + 1, 100))) > 0:
            read(wake_fd, buf8.ctypes.data, 8)
        head = status[CYCLES]
        if next_seq < 0:
            next_seq = head + (-head) % step
        if head - next_seq > cap // 2:           # fell far behind: jump to the present
            next_seq = head - head % step
        while next_seq < head:
            row = ring[next_seq % cap]
            if np.int64(row[1]) == next_seq:
                pack_sample(row, msg, at, cols, bank_offsets, dac_lsb_v, scratch)
                if np.int64(row[1]) == next_seq:                 # not overwritten meanwhile
                    if zmq_send(sock, topic.ctypes.data, topic.size, ZMQ_DONTWAIT | ZMQ_SNDMORE) < 0:
                        counts[DROPPED] += 1
                    else:
                        zmq_send(sock, msg.ctypes.data, msg.size, ZMQ_DONTWAIT)
                        counts[SENT] += 1
            next_seq += step
    return next_seq


def warm_up(layout, controller_offsets):
    """Compile (or load from the cache) the kernels with the real types, sending
    nothing (halt set).  False when libzmq cannot be called from numba."""
    from hal.rt_clock import timespec
    from maglevd.net.zmq_nogil import load
    from maglevd.rt.shared import new_status
    if load() is None:
        return False
    tpl = SampleTemplate(layout, 1.0, controller_offsets)
    ring = np.zeros((4, layout.width))
    pack_sample(ring[0], tpl.msg, tpl.at, tpl.cols, tpl.bank_offsets, tpl.dac_lsb_v, tpl.scratch)
    publish_samples(ring, new_status(), -1, 0, tpl.msg[:1], tpl.msg, tpl.at, tpl.cols, tpl.bank_offsets,
                    tpl.dac_lsb_v, tpl.scratch, -1, 1, 0, np.ones(1, dtype=np.int64), np.zeros(2, dtype=np.int64),
                    np.zeros(2, dtype=np.int32), np.zeros(1, dtype=np.int64), timespec())
    return True
