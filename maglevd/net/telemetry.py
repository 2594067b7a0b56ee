"""ZeroMQ PUB telemetry: decimated samples and the daemon's status.

Multipart [topic, payload], payload a msgpack map (README "Telemetry"):
  maglev/sample  every (loop rate / telemetry.rate_hz)-th sample: timestamp,
                 seq, pose, ref, error, i, i_cmd, dac_v, timing
  maglev/status  twice a second: state, controller, counters, timing percentiles
Never blocks the loop: it reads the shared ring, sends with NOBLOCK under a
low high-water mark, and counts what it had to drop.
"""
import os
import select
import threading
import time

import msgpack
import numpy as np
import zmq

from hal.channels import ChannelMap
from hal.stage_names import COIL_NAMES, DOF_NAMES
from maglevd.controllers.layout import COMMON_STATE
from maglevd.net import zmq_nogil
from maglevd.rt import thread_probe

S_REF, S_I_CMD = COMMON_STATE.offset("ref"), COMMON_STATE.offset("i_cmd")
STATUS_PERIOD_NS = 500_000_000


def check_endpoint(endpoint, allow_remote, what, allow_key=None):
    """Refuse binding anything but loopback or ipc unless the config allows it.

    `allow_key` is the config key that allows it, named in the error; by default
    daemon.allow_remote_control for "daemon.control_endpoint", else `what`.allow_remote."""
    if endpoint.startswith("ipc://") or endpoint.startswith("inproc://"):
        return
    if endpoint.startswith("tcp://"):
        host = endpoint[len("tcp://"):].rsplit(":", 1)[0].strip("[]")
        if host in ("127.0.0.1", "localhost", "::1") or host.startswith("127."):
            return
        if allow_remote:
            return
        if allow_key is None:
            allow_key = {"daemon.control_endpoint": "daemon.allow_remote_control"}.get(what, f"{what}.allow_remote")
        raise ValueError(f"{what} {endpoint}: binds beyond loopback; set {allow_key}: true to expose it "
                         '(see README.md, "The real-time daemon", Security)')
    raise ValueError(f"{what} {endpoint}: expected tcp://host:port or ipc://path")


def sample_payload(t, seq, pose, ref, i, i_cmd, dac_v, lateness_us, exec_us):
    """The maglev/sample map, the same for the live daemon and for replay."""
    return {
        "timestamp": float(t), "seq": int(seq),
        "pose": {n: float(pose[k]) for k, n in enumerate(DOF_NAMES)},
        "ref": {n: float(ref[k]) for k, n in enumerate(DOF_NAMES)},
        "error": {n: float(pose[k] - ref[k]) for k, n in enumerate(DOF_NAMES)},
        "i": {n: float(i[k]) for k, n in enumerate(COIL_NAMES)},
        "i_cmd": {n: float(i_cmd[k]) for k, n in enumerate(COIL_NAMES)},
        "dac_v": {n: float(dac_v[k]) for k, n in enumerate(COIL_NAMES)},
        "timing": {"lateness_us": float(lateness_us), "exec_us": float(exec_us)},
    }


def native_packer(config):
    """True when the config asks for the GIL-free packer and nothing needs the sample
    dicts (the Foxglove bridge does): the publisher then runs it, and the daemon's
    warm-up compiles it."""
    return config["telemetry"]["packer"] == "native" and not config["foxglove"]["enabled"]


def fifo_permitted(priority):
    """Whether this process may put a thread at SCHED_FIFO `priority`."""
    return thread_probe.permitted(lambda tid: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority)))


def tune_io_threads(context, priority, cpus):
    """libzmq's own I/O thread (it moves every message onto the wire) at SCHED_FIFO
    `priority` and on `cpus` (the loop's CPU left out): otherwise a message the
    publisher sent waits behind the logger's compression.  Context options, set
    before the context's first socket.  Returns what was applied.  libzmq aborts
    the process when it may not set the policy, so it is asked only if permitted."""
    for cpu in cpus:
        context.set(zmq.THREAD_AFFINITY_CPU_ADD, cpu)
    if priority > 0 and fifo_permitted(priority):
        context.set(zmq.THREAD_SCHED_POLICY, os.SCHED_FIFO)
        context.set(zmq.THREAD_PRIORITY, priority)
        return f"SCHED_FIFO {priority} on CPUs {list(cpus)}"
    return f"SCHED_OTHER on CPUs {list(cpus)}"


class TelemetryPublisher(threading.Thread):
    def __init__(self, context, config, ring, layout, status, rate_hz, controller_offsets, status_fn, bridge=None):
        super().__init__(name="maglevd-telemetry", daemon=True)
        tel = config["telemetry"]
        self.endpoint = tel["endpoint"]
        self.sock = context.socket(zmq.PUB)
        self.sock.setsockopt(zmq.SNDHWM, tel["hwm"])
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.bind(self.endpoint)
        self.endpoint = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self.ring, self.layout, self.status = ring, layout, status
        self.step = max(1, int(round(rate_hz / tel["rate_hz"])))
        self.dac_lsb = ChannelMap.from_config(config["hal"]).dac_lsb_v
        self.controller_offsets = controller_offsets     # bank index -> offset of its state in ctrl
        self.status_fn = status_fn
        self.bridge = bridge                             # maglevd.net.foxglove_bridge, or None
        # the loop writes this eventfd every `step` samples (params P_NOTIFY_*): the
        # publisher sleeps on it instead of polling
        self.wake_fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        self.priority = tel["priority"]
        # samples packed by the GIL-free kernel unless asked otherwise, or a bridge takes dicts
        self.native = native_packer(config) and zmq_nogil.load() is not None
        self._halt = threading.Event()
        self._halt_flag = np.zeros(1, dtype=np.int64)   # the same, for the native kernel
        self._counts = np.zeros(2, dtype=np.int64)         # sent, dropped from Python
        self._native_counts = np.zeros(2, dtype=np.int64)  # the same, from the kernel

    def _sample(self, row):
        pose = row[self.layout.pose]
        ctrl = row[self.layout.ctrl]
        off = self.controller_offsets.get(int(ctrl[0]))
        ref = ctrl[off + S_REF:off + S_REF + 5] if off is not None else [0.0] * 5
        i_cmd = ctrl[off + S_I_CMD:off + S_I_CMD + 5] if off is not None else [0.0] * 5
        timing = row[self.layout.timing]
        return sample_payload(row[0], row[1], pose, ref, row[self.layout.i], i_cmd, row[self.layout.dac] * self.dac_lsb,
                              timing[0] * 1e-3, timing[1] * 1e-3)

    @property
    def sent(self):
        return int(self._counts[0] + self._native_counts[0])

    @property
    def dropped(self):
        return int(self._counts[1] + self._native_counts[1])

    def _send(self, topic, payload):
        if self.bridge is not None:
            self.bridge.publish(topic, payload)
        try:
            self.sock.send_multipart([topic, msgpack.packb(payload)], flags=zmq.NOBLOCK)
            self._counts[0] += 1
        except zmq.Again:
            self._counts[1] += 1

    def _raise_priority(self):
        """SCHED_FIFO at telemetry.priority for this thread (on the Python CPU, not the
        loop's): woken by the loop, it must not wait a scheduler tick behind the
        logger's compression.  Its work is small (~30 us per sample sent)."""
        if self.priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        except (PermissionError, OSError):
            pass

    def run(self):
        self._raise_priority()
        (self._run_native if self.native else self._run_python)()
        self.sock.close(0)              # the socket in its own thread (zmq sockets are not thread-safe)
        if self.bridge is not None:
            self.bridge.stop()

    def _run_native(self):
        """Samples packed and sent by a numba kernel holding no GIL (sample_packer);
        between its returns, every 0.5 s, this thread sends the status."""
        from hal.rt_clock import timespec
        from maglevd.net.sample_packer import SampleTemplate, publish_samples
        tpl = SampleTemplate(self.layout, self.dac_lsb, self.controller_offsets)
        topic = np.frombuffer(b"maglev/sample", dtype=np.uint8).copy()
        pollfd, buf8, ts = np.zeros(2, dtype=np.int32), np.zeros(1, dtype=np.int64), timespec()
        sock = self.sock.underlying
        next_seq = -1
        while not self._halt.is_set():
            self._send(b"maglev/status", self.status_fn())
            until_ns = time.monotonic_ns() + STATUS_PERIOD_NS
            next_seq = publish_samples(self.ring, self.status, self.wake_fd, sock, topic, tpl.msg, tpl.at, tpl.cols,
                                       tpl.bank_offsets, tpl.dac_lsb_v, tpl.scratch, next_seq, self.step, until_ns,
                                       self._halt_flag, self._native_counts, pollfd, buf8, ts)

    def _run_python(self):
        """Samples built as dicts and packed in Python: with a Foxglove bridge, which
        takes the dicts, or where libzmq cannot be called from numba."""
        from maglevd.rt.shared import CYCLES
        cap = self.ring.shape[0]
        next_seq = None
        next_status = 0.0
        poller = select.poll()
        poller.register(self.wake_fd, select.POLLIN)
        while not self._halt.is_set():
            if poller.poll(max(0.0, min(next_status - time.monotonic(), 0.1)) * 1000.0):
                try:
                    os.eventfd_read(self.wake_fd)
                except BlockingIOError:
                    pass
            head = int(self.status[CYCLES])
            if next_seq is None:                       # the rows the loop wakes us for: multiples of step
                next_seq = head + (-head) % self.step
            if head - next_seq > cap // 2:            # fell far behind: jump to the present
                next_seq = head - (head % self.step)
            while next_seq < head:
                row = self.ring[next_seq % cap].copy()
                if int(row[1]) == next_seq:             # not yet overwritten
                    self._send(b"maglev/sample", self._sample(row))
                next_seq += self.step
            now = time.monotonic()
            if now >= next_status:
                self._send(b"maglev/status", self.status_fn())
                next_status = now + STATUS_PERIOD_NS * 1e-9

    def stop(self, timeout=2.0):
        """Halt the thread and wait for it; the eventfd is closed here, by its owner,
        once the thread is gone (the thread runs at SCHED_FIFO and can see the halt
        and return before this write: closing the fd there made this write fail,
        or land in whatever file had reused the number)."""
        self._halt.set()
        self._halt_flag[0] = 1
        if self.wake_fd < 0:                           # stopped already
            return
        os.eventfd_write(self.wake_fd, 1)              # wake a kernel waiting in poll
        if self.is_alive():
            self.join(timeout)
        if not self.is_alive() and self.wake_fd >= 0:
            os.close(self.wake_fd)
            self.wake_fd = -1
