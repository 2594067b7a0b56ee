"""`maglevd run`: the real-time daemon's lifecycle.

Threads (cf. cactus-rt): the loop thread runs maglevd.rt.loop.run_realtime
with the GIL released, pinned and SCHED_FIFO where granted; around it, in
Python, the logger (maglevd.log.drain), the telemetry publisher, the control
server (answering through maglevd.daemon.control_api) and the systemd
watchdog.  They share only the preallocated arrays of maglevd.rt.shared.
Lifecycle: idle -> armed -> running -> stopping -> stopped, or fault; each
change is an event in /maglev/event.
"""
import json
import os
import signal
import sys
import threading
import time

import numpy as np
import yaml
import zmq

from hal.backends import make_card
from hal.rt_clock import timespec
from maglevd import __version__
from maglevd.controllers import bank
from maglevd.controllers.table import NAMES
from maglevd.daemon import host_lock, rt_host, runtime_dir
from maglevd.daemon.auto_reset import AutoReset
from maglevd.daemon.control_api import ControlApi
from maglevd.daemon.sd_notify import Notifier, WatchdogPinger, watchdog_interval_s
from maglevd.daemon.status import telemetry_status
from maglevd.log.drain import LogDrain
from maglevd.log.retention import LogLimits
from maglevd.log.sample_log import SampleLog
from maglevd.net.bind_check import check_bindable, check_tcp_port
from maglevd.net import sample_packer
from maglevd.net.control_server import ControlServer
from maglevd.net.telemetry import TelemetryPublisher, check_endpoint, native_packer, tune_io_threads
from maglevd.rt import shared as sh
from maglevd.rt.wiring import loop_params, make_loop
from maglevd.safety import faults
from maglevd.safety.monitor import S_LATCH

EXIT_STOPPED, EXIT_FAULT = 0, 3
GIL_SWITCH_S = 0.0002
PARK_TOLERANCE_M = 20e-6        # the pose is on the stop within this
PARK_SETTLE_S = 0.1             # held there this long before 0 V
# systemd's watchdog runs until the process exits, and closing the threads and the log
# after the loop, then the interpreter's teardown, took 0.5-1.1 s here (a unit stopped
# during that ended Result=watchdog): the watchdog is fed through the shutdown for at
# most this long (under the unit's TimeoutStopSec=20, which catches a hung one)
SHUTDOWN_FEED_S = 15.0


def say(message):
    """A line in the daemon's own output (the journal under systemd, daemon.log under `maglevd start`)."""
    print(f"maglevd: {message}", file=sys.stderr, flush=True)


def _rt_throttled():
    return (rt_host.rt_throttling()[0] or 0) >= 0


class Daemon:
    def __init__(self, config, log_path, config_source="", duration_s=None):
        self.config = config
        self.config_source = config_source
        self.log_path = log_path
        self.rate = config["loop"]["rate_hz"]
        self.duration_s = duration_s
        self.pid = os.getpid()
        self.features = {}
        self.started_at = time.time()
        self.stop_reason = None
        self.notifier = None
        self.telemetry = None
        self.final_fault = None
        self.host_claim = None
        self._park = None
        self._restore_throttling = None
        self.loop_error = None
        self._shutdown_since = None     # monotonic s when the loop had ended (_start_watchdog)
        d = config["daemon"]
        self.runtime_dir = runtime_dir.ensure_private(runtime_dir.resolve(d["runtime_dir"]))
        self.control_endpoint = runtime_dir.control_endpoint(self.runtime_dir, d["control_endpoint"])
        check_endpoint(self.control_endpoint, d["allow_remote_control"], "daemon.control_endpoint")
        if config["telemetry"]["enabled"]:
            check_endpoint(config["telemetry"]["endpoint"], config["telemetry"]["allow_remote"], "telemetry")
        self.lock = runtime_dir.InstanceLock(self.runtime_dir)

    def _check_endpoints(self):
        """Every port the daemon binds, tried before anything is compiled or armed."""
        tel, fox = self.config["telemetry"], self.config["foxglove"]
        if self.control_endpoint.startswith("tcp://"):
            check_bindable(self.control_endpoint, "daemon.control_endpoint")
        if tel["enabled"]:
            check_bindable(tel["endpoint"], "telemetry.endpoint")
            if fox["enabled"]:
                check_tcp_port(fox["host"], fox["port"], "foxglove.port")

    # -- what the control API and the status read ------------------------------------
    def request_stop(self, reason):
        """Stop: park the carrier first when that is possible (daemon.park_on_stop),
        then the loop drives the outputs safe and returns.  A second request while
        parking stops at once."""
        self.stop_reason = self.stop_reason or reason
        if self._park is None and self._can_park():
            self._park = threading.Thread(target=self._park_then_stop, name="maglevd-park", daemon=True)
            self._park.start()
        else:
            self.status[sh.STOP_REQUEST] = 1
        if self.notifier:
            self.notifier.stopping()

    def _can_park(self):
        if not self.config["daemon"]["park_on_stop"] or int(self.status[sh.STATE]) != sh.RUNNING:
            return False
        return self.active_index() in self.loop.state_offsets()       # a controller with a reference runs

    def _park_then_stop(self):
        """Steer the carrier onto its -X stop: the range, stuck and travel checks are
        held off (the stop lies beyond the travel limit, and a lateral sensor reads
        its rail there), the reference X goes to the stop at safety.park_speed
        (controllers.reference rate limit), and once the pose is there the loop stops
        (0 V): the carrier touches the stop at that speed instead of falling onto it
        from the operating point.  Its progress is logged."""
        stop = self.config["safety"]["stop_lateral_m"]
        speed = self.config["safety"]["park_speed"]
        pose_x = self.loop.layout.pose.start
        x0 = float(self.ring[(int(self.status[sh.CYCLES]) - 1) % self.ring.shape[0], pose_x])
        duration = abs(x0 + stop) / speed + PARK_SETTLE_S + 1.0
        reply = {"ok": False, "error": "the loop is not running"}
        if self.control_api.hold_off(duration + 0.5) is not None:        # the stop is beyond the travel limit
            reply = self.control_api.set_gains({"controller.reference.X": -stop,
                                                "controller.reference_rate.X": speed})
        parked = False
        if reply.get("ok"):
            deadline = time.monotonic() + duration
            while time.monotonic() < deadline and int(self.status[sh.STATE]) == sh.RUNNING:
                x = float(self.ring[(int(self.status[sh.CYCLES]) - 1) % self.ring.shape[0], pose_x])
                if x <= -stop + PARK_TOLERANCE_M:
                    time.sleep(PARK_SETTLE_S)
                    parked = True
                    break
                time.sleep(0.005)
        self.drain.event("park", {"parked": parked, "stop": "-X", "speed_m_s": speed,
                                  "from_x_m": x0, "error": reply.get("error")})
        say("carrier parked on its -X stop" if parked else "could not park the carrier; outputs to 0 V")
        self.status[sh.STOP_REQUEST] = 1

    def active_index(self):
        """Table index of the controller running now."""
        return int(self.loop.ctrl[0][bank.ACTIVE])

    # -- set-up -------------------------------------------------------------------
    def _realtime_loop(self, loop, ring, status, mailbox, timing, params):
        loop.entry.run_realtime(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, ring,
                                loop.layout.timing.start, status, mailbox, timing, params, timespec())

    def _warm_up(self):
        """Compile the loop with the real types on a throwaway card, before arming."""
        t0 = time.perf_counter()
        card = make_card(self.config)
        card.open_for_warm_up()                  # a hardware card's outputs are not touched
        loop = make_loop(self.config, card, live_switch=True)
        self._realtime_loop(loop, np.zeros((64, loop.layout.width)), sh.new_status(), sh.new_mailbox(bank.G_END),
                            sh.new_timing(), loop_params(self.config, 20, _rt_throttled()))
        card.close()
        if self.config["telemetry"]["enabled"] and native_packer(self.config):
            sample_packer.warm_up(loop.layout, loop.state_offsets())     # the publisher's GIL-free kernel
        return time.perf_counter() - t0

    def _claim_host(self):
        """malloc thresholds, mlockall and the kernel's RT throttling, each reported
        as granted or refused."""
        d = self.config["daemon"]
        self.features["malloc"] = rt_host.tune_malloc()
        if d["lock_memory"]:
            self.features["mlockall"] = rt_host.lock_memory()
        if d["rt_throttling"] == "disable":
            self.features["rt_throttling"], self._restore_throttling = rt_host.disable_throttling()
        else:
            stale = rt_host.recover_throttling()       # left off by instances that were killed
            self.features["rt_throttling"] = rt_host.describe_throttling() + (f" ({stale})" if stale else "")

    def _build(self):
        """The card, the loop's arrays and the shared arrays around them."""
        self.card = make_card(self.config)
        self.card.open()
        self.loop = make_loop(self.config, self.card, live_switch=True)
        cap = int(self.config["daemon"]["ring_seconds"] * self.rate)
        self.ring = sh.new_ring(cap, self.loop.layout.width)
        self.status, self.timing = sh.new_status(), sh.new_timing()
        self.mailbox = sh.new_mailbox(bank.G_END)
        max_cycles = int(round(self.duration_s * self.rate)) if self.duration_s else 0
        self.params = loop_params(self.config, max_cycles, _rt_throttled())    # after the throttling decision

    def _log_file_name(self, part):
        """The file for log part `part`; never one that exists (a restart must not
        overwrite the log of the run before it)."""
        base, ext = os.path.splitext(self.log_path)
        ext = ext or ".mcap"
        path = self.log_path if part == 0 else f"{base}-{part:04d}{ext}"
        n = 1
        while os.path.exists(path):
            path = f"{base}-{part:04d}.{n}{ext}" if part else f"{base}.{n}{ext}"
            n += 1
        return path

    def _open_log(self, part):
        log = SampleLog(self._log_file_name(part), self.loop.layout, self.card.channels, self.rate, card=self.card,
                        controllers=self.loop.logged, active_col=0, with_timing=True,
                        compression=self.config["log"]["compression"],
                        block_rows=self.config["log"]["chunk_samples"],
                        writer_nice=self.config["log"]["writer_nice"])
        derived = getattr(self.card, "derived", None) or {}
        log.add_config(yaml.safe_dump(self.config, sort_keys=False),
                       {k: f"{v:.9g} {u}  ({how})" for k, (v, u, how) in derived.items()})
        log.event(0.0, "start", json.dumps({"mode": "realtime", "rate_hz": self.rate, "part": part,
                                            "config": self.config_source, "maglevd": __version__}))
        return log

    def _start_io_threads(self):
        """Logger, control server and telemetry (and Foxglove), all before the loop.
        The GIL's switch interval goes from 5 ms to GIL_SWITCH_S: a publisher woken
        by the loop would otherwise wait up to 5 ms for the logger's encoding."""
        sys.setswitchinterval(GIL_SWITCH_S)
        lg = self.config["log"]
        self.drain = LogDrain(self._open_log, self.ring, self.status, self.loop.safety[1], lg["chunk_samples"],
                              int(lg["rotate_mb"] * 1e6), lg["rotate_s"], LogLimits.from_config(self.log_path, lg))
        self.drain.event("config", {"warm_up_s": round(self._compile_s, 3), "controller": NAMES[self.active_index()]})
        self.context = zmq.Context()
        self.features["zmq_io_thread"] = tune_io_threads(self.context, self.config["telemetry"]["io_priority"],
                                                         sorted(self._other_cpus()))
        self.control_api = ControlApi(self)
        self.control = ControlServer(self.context, self.control_endpoint, self.control_api)
        path = runtime_dir.ipc_path(self.control_endpoint)
        if path:
            os.chmod(path, 0o600)
        if self.config["telemetry"]["enabled"]:
            bridge = None
            fox = self.config["foxglove"]
            if fox["enabled"]:
                from maglevd.net.foxglove_bridge import FoxgloveBridge
                bridge = FoxgloveBridge(fox["host"], fox["port"], fox["allow_remote"])
                self.features["foxglove"] = f"ws://{fox['host']}:{bridge.port}"
            self.telemetry = TelemetryPublisher(self.context, self.config, self.ring, self.loop.layout, self.status,
                                                self.rate, self.loop.state_offsets(),
                                                lambda: telemetry_status(self), bridge)
            self.features["telemetry_packer"] = "native (no GIL)" if self.telemetry.native else "python"
            self.params[sh.P_NOTIFY_FD] = self.telemetry.wake_fd       # the loop wakes it (event-driven)
            self.params[sh.P_NOTIFY_EVERY] = self.telemetry.step
        self._keep_threads_off_the_loop_cpu()
        self.drain.start()
        self.control.start()
        if self.telemetry:
            self.telemetry.start()

    def _other_cpus(self):
        """This process's CPUs but the one the loop pins itself to (ask before the
        mask is narrowed)."""
        return set(os.sched_getaffinity(0)) - {host_lock.loop_cpu(self.config["daemon"]["cpu"])}

    def _keep_threads_off_the_loop_cpu(self):
        """The Python threads (created after this) stay off the CPU the loop pins itself to."""
        cpus = set(os.sched_getaffinity(0))
        others = self._other_cpus()
        if others:
            os.sched_setaffinity(0, others)
            self._loop_cpu_mask = cpus
            self.features["other_threads"] = f"CPUs {sorted(others)}"

    # -- run ---------------------------------------------------------------------------
    def _loop_thread(self):
        if getattr(self, "_loop_cpu_mask", None):
            os.sched_setaffinity(0, self._loop_cpu_mask)       # back to the full mask, then pin
        self.features.update(rt_host.request_for_loop_thread(self.config["daemon"]))
        try:
            self._realtime_loop(self.loop, self.ring, self.status, self.mailbox, self.timing, self.params)
        except Exception as e:        # never leaves the stage powered on a Python error
            self.loop_error = e
            self.card.safe_output(self.card.device, 0.0)
            self.status[sh.STATE] = sh.FAULT

    def _start_watchdog(self):
        """WATCHDOG=1 only while the loop's heartbeat moves: a stalled loop is killed
        by systemd (and restarted), a faulted loop that still cycles is not (its
        outputs are safe and it waits for a reset).  Once the loop has ended, for
        SHUTDOWN_FEED_S while the daemon shuts down."""
        interval = watchdog_interval_s()
        if not interval:
            return None
        last = [-1]

        def fresh():
            if self._shutdown_since is not None:
                return time.monotonic() - self._shutdown_since < SHUTDOWN_FEED_S
            now = int(self.status[sh.CYCLES])
            ok = now != last[0] and int(self.status[sh.STATE]) in (sh.RUNNING, sh.FAULT)
            last[0] = now
            return ok
        pinger = WatchdogPinger(self.notifier, interval, fresh)
        pinger.start()
        return pinger

    def _shut_down(self):
        """After the loop returned: the stop event, then the threads, the log, the card."""
        detail = {"reason": self.stop_reason or "duration", "fault": faults.describe(self.loop.safety[1]),
                  "cycles": int(self.status[sh.CYCLES]), "overruns": int(self.status[sh.OVERRUNS])}
        if self.loop_error:
            detail["error"] = repr(self.loop_error)
        self.drain.event("stop", detail)
        if self.telemetry:
            self.telemetry.stop()
            self.telemetry.join(2)
        self.control.stop()
        self.control.join(2)
        self.drain.stop()
        self.drain.join()
        self.drain.close()
        self.card.close()

    def run(self, on_ready=None):
        """Run to the end; returns the exit status (EXIT_STOPPED, or EXIT_FAULT)."""
        self.lock.acquire()
        self.notifier = Notifier()
        try:
            # one host, several daemons: the loop CPU and every TCP port are claimed host-wide first,
            # so a second instance is refused with the first one named
            self.host_claim = host_lock.HostClaim.acquire(
                host_lock.loop_cpu(self.config["daemon"]["cpu"]),
                host_lock.ports_from_config(self.config, self.control_endpoint),
                self.runtime_dir, self.config_source)
            self.features["host_claim"] = self.host_claim.describe()
            self._check_endpoints()
            make_card(self.config).check()         # a hardware card that is missing or miswired: now, not after the compile
            say("warming up: the loop's kernels (compiled once per machine, then loaded from the cache)")
            self._compile_s = self._warm_up()
            say(f"warm-up {self._compile_s:.2f} s")
            # from here the host is changed (RT throttling off): a SIGTERM must end in the
            # `finally` below, not kill the process with it still off.  Until the loop can be
            # stopped, a signal is only noted, then acted on.
            early = []
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda signum, frame: early.append(signal.Signals(signum).name))
            self._claim_host()
            self._build()
            self._start_io_threads()
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda signum, frame: self.request_stop(signal.Signals(signum).name))
            if early:
                self.request_stop(early[0])
            loop = threading.Thread(target=self._loop_thread, name="maglevd-loop", daemon=True)
            loop.start()
            while int(self.status[sh.STATE]) < sh.RUNNING and loop.is_alive():
                time.sleep(0.001)
            pinger = self._start_watchdog()
            self.notifier.ready(status=f"running at {self.rate:.0f} Hz, controller {NAMES[self.active_index()]}")
            self.drain.event("realtime", self.features)
            if on_ready:
                on_ready(self)
            auto = AutoReset(self.config)
            while loop.is_alive():
                loop.join(0.1)
                fault = faults.describe(self.loop.safety[1]) if int(self.status[sh.STATE]) == sh.FAULT else None
                if auto.due(fault):
                    reply = self.control_api.reset()
                    self.drain.event("auto_reset", {"cleared": fault, "ok": reply.get("ok"),
                                                    "error": reply.get("error")})
                    auto.done()
            self._shutdown_since = time.monotonic()
            self.notifier.stopping()          # (again, if a stop request already said so)
            faulted = int(self.loop.safety[1][S_LATCH]) != 0
            self.final_fault = faults.describe(self.loop.safety[1])
            self._shut_down()
            if pinger:
                pinger.stop()
                self.notifier.watchdog()      # the interpreter's teardown (0.4-0.8 s measured) gets a whole WatchdogSec
            return EXIT_FAULT if faulted else EXIT_STOPPED
        finally:
            restored = rt_host.restore_throttling(self._restore_throttling)
            if restored:
                say(f"RT throttling: {restored}")
            if self.host_claim:
                self.host_claim.release()
            self.notifier.close()
            self.lock.release()
