"""`maglevd run`: the real-time daemon.

Threads (cf. cactus-rt): the loop thread runs maglevd.rt.loop.run_realtime
with the GIL released, pinned and SCHED_FIFO where granted; around it, in
Python, the logger (log_drain), the telemetry publisher, the control server
and the systemd watchdog.  They share only the preallocated arrays of
maglevd.rt.shared.  Lifecycle: idle -> armed -> running -> stopping ->
stopped, or fault; each change is an event in /maglev/event.
"""
import copy
import json
import os
import signal
import threading
import time

import numpy as np
import yaml
import zmq

from maglevd import __version__
from maglevd.daemon import rt_host as rt_features, runtime_dir
from maglevd.rt import shared as sh
from maglevd.config.loader import ConfigError, apply_override
from maglevd.net.control_server import ControlServer
from maglevd.controllers import bank
from maglevd.rt.kinematics import geometry
from maglevd.log.drain import LogDrain
from maglevd.rt.wiring import make_card
from hal.rt_clock import timespec
from maglevd.rt.loop import run_realtime
from maglevd.safety import faults
from maglevd.safety.monitor import S_CHANNEL, S_LATCH, S_SAMPLE, build_limits, new_state as new_safety_state
from maglevd.log.sample_log import LoggedController, SampleLog
from maglevd.rt.sample_row import RowLayout
from maglevd.daemon.sd_notify import Notifier, WatchdogPinger, watchdog_interval_s
from maglevd.net.telemetry import TelemetryPublisher, check_endpoint

SWITCH_NAMES = {"none": "none", "pid": None, "pid_kinematic": "pid_kinematic", "kinematic": "pid_kinematic",
                "pid_naive": "pid_naive", "naive": "pid_naive", "adaptive": "adaptive"}


def _loop_arrays(config, card):
    ch = card.channels
    gains, state = bank.make_bank_arrays(config)
    safety = (build_limits(config), new_safety_state())
    io = (ch.converter(), ch.adc_zero_v, ch.adc_scale, geometry(config["kinematics"]))
    buf = (np.zeros(ch.n_adc, np.int32), np.zeros(ch.n_adc), np.zeros(5), np.zeros(ch.n_dac),
           np.zeros(ch.n_dac, np.int32), np.zeros(card.n_aux))
    layout = RowLayout(ch.n_adc, ch.n_dac, card.n_aux, state.shape[0])
    return (gains, state), safety, io, buf, layout


def _params(config, max_cycles):
    d = config["daemon"]
    rate = config["loop"]["rate_hz"]
    p = np.zeros(sh.N_PARAMS, dtype=np.int64)
    p[sh.P_PERIOD_NS] = int(round(1e9 / rate))
    throttled = (rt_features.rt_throttling()[0] or 0) >= 0
    # sleep part of every cycle; with RT throttling on, half of it
    spin_us = (0.5 if throttled else 0.9) * 1e6 / rate if d["spin_us"] is None else d["spin_us"]
    p[sh.P_SPIN_NS] = int(spin_us * 1000)
    p[sh.P_POLICY] = sh.POLICY_SKIP if d["overrun_policy"] == "skip" else sh.POLICY_CATCH_UP
    p[sh.P_FAULT_AFTER] = d["fault_after_overruns"]
    p[sh.P_GRACE] = int(d["grace_s"] * rate)
    p[sh.P_MAX_CYCLES] = max_cycles
    return p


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
        self._restore_throttling = None
        self._mailbox_lock = threading.Lock()
        self._mailbox_seq = 0
        self.loop_error = None
        d = config["daemon"]
        self.runtime_dir = runtime_dir.ensure_private(runtime_dir.resolve(d["runtime_dir"]))
        self.control_endpoint = runtime_dir.control_endpoint(self.runtime_dir, d["control_endpoint"])
        check_endpoint(self.control_endpoint, d["allow_remote_control"], "daemon.control_endpoint")
        if config["telemetry"]["enabled"]:
            check_endpoint(config["telemetry"]["endpoint"], config["telemetry"]["allow_remote"], "telemetry")
        self.lock = runtime_dir.InstanceLock(self.runtime_dir)

    # -- set-up -------------------------------------------------------------------
    def _warm_up(self):
        """Compile the loop with the real types on a throwaway card, before arming."""
        t0 = time.perf_counter()
        card = make_card(self.config)
        card.open()
        ctrl, safety, io, buf, layout = _loop_arrays(self.config, card)
        ring = np.zeros((64, layout.width))
        status, timing = sh.new_status(), sh.new_timing()
        mailbox = sh.new_mailbox(bank.G_END)
        run_realtime(card.read_adc, card.write_dac, card.safe_output, bank.step, card.device, io, ctrl, safety, buf,
                     ring, layout.timing.start, status, mailbox, timing, _params(self.config, 20), timespec())
        card.close()
        return time.perf_counter() - t0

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
        path = self._log_file_name(part)
        controllers = [LoggedController(name, module.STATE, bank.S_BOUNDS[k], k)
                       for k, (name, module) in enumerate(zip(bank.NAMES, bank.MODULES)) if name != "none"]
        log = SampleLog(path, self.layout, self.card.channels, self.rate, with_truth=self.card.n_aux > 0,
                        controllers=controllers, active_col=0, with_timing=True,
                        compression=self.config["log"]["compression"])
        config_yaml = yaml.safe_dump(self.config, sort_keys=False)
        log.add_config(config_yaml, {k: f"{v:.9g} {u}  ({how})" for k, (v, u, how) in
                                     (getattr(self.card, "derived", None) or {}).items()})
        log.event(0.0, "start", json.dumps({"mode": "realtime", "rate_hz": self.rate, "part": part,
                                            "config": self.config_source, "maglevd": __version__}))
        return log

    # -- the API the control server calls -----------------------------------------------
    def _post(self, kind, index, data, require_running=True):
        with self._mailbox_lock:
            mb = self.mailbox
            n = len(data)
            mb[sh.MB_DATA:sh.MB_DATA + n] = data
            mb[sh.MB_KIND], mb[sh.MB_INDEX], mb[sh.MB_LEN] = kind, index, n
            self._mailbox_seq += 1
            seq = self._mailbox_seq
            mb[sh.MB_SEQ] = seq                      # published last
            deadline = time.monotonic() + 2.0
            while int(self.status[sh.APPLIED]) != seq:
                state = int(self.status[sh.STATE])
                cycling = state in (sh.RUNNING, sh.FAULT)          # a faulted loop still cycles
                stopped = not cycling or (require_running and state != sh.RUNNING)
                if stopped or time.monotonic() > deadline:
                    return None
                time.sleep(0.0005)
            return int(self.status[sh.APPLIED_SAMPLE])

    def set_gains(self, values):
        new = copy.deepcopy(self.config)
        for key, value in values.items():
            if not key.startswith("controller."):
                return {"ok": False, "error": f"{key}: only controller.* keys change live"}
            if key in ("controller.type", "controller.partition"):
                return {"ok": False, "error": f"{key}: use 'maglevd switch' to change the controller"}
            try:
                apply_override(new, key, value, "set_gains")
            except ConfigError as e:
                return {"ok": False, "error": str(e)}
        gains, _ = bank.make_bank_arrays(new, active=int(self.ctrl[0][bank.ACTIVE]))
        sample = self._post(sh.CMD_GAINS, 0, gains[2:], require_running=False)
        if sample is None:
            return {"ok": False, "error": "the loop is not running; gains unchanged"}
        # CMD_GAINS writes from gains[0]: the active and pending slots stay the loop's own
        self.config = new
        self.drain.event("gains", {"values": values, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "applied_at_sample": sample}

    def switch(self, name):
        if name not in SWITCH_NAMES:
            return {"ok": False, "error": f"unknown controller {name!r}; expected one of {', '.join(SWITCH_NAMES)}"}
        target = SWITCH_NAMES[name] or "pid_" + self.config["controller"]["partition"]
        index = bank.NAMES.index(target)
        sample = self._post(sh.CMD_SWITCH, index, [])
        if sample is None:
            return {"ok": False, "error": "the loop is not running; controller unchanged"}
        ctrl = self.config["controller"]
        if target.startswith("pid_"):
            ctrl["type"], ctrl["partition"] = "pid", target[4:]
        else:
            ctrl["type"] = target
        self.drain.event("switch", {"controller": target, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "controller": target, "applied_at_sample": sample}

    def _sample_time(self, seq):
        """The time (s) of sample seq, read from the ring once the loop has written it."""
        deadline = time.monotonic() + 1.0
        row = self.ring[seq % self.ring.shape[0]]
        while int(row[1]) != seq and time.monotonic() < deadline:
            time.sleep(0.0005)
        return float(row[0]) if int(row[1]) == seq else seq / self.rate

    def fault_detail(self):
        code = int(self.safety[1][S_LATCH])
        if code == 0:
            return None
        return {"cause": faults.NAMES[code], "what": faults.WHAT.get(code, ""),
                "channel": int(self.safety[1][S_CHANNEL]), "sample": int(self.safety[1][S_SAMPLE])}

    def reset(self):
        if int(self.status[sh.STATE]) != sh.FAULT:
            return {"ok": True, "detail": "no fault to reset"}
        fault = self.fault_detail()
        _, fresh = bank.make_bank_arrays(self.config, active=int(self.ctrl[0][bank.ACTIVE]))
        sample = self._post(sh.CMD_RESET, 0, fresh, require_running=False)
        if sample is None or int(self.status[sh.RESET_REFUSED]):
            return {"ok": False, "error": f"the cause of the fault is still present ({fault['cause'] if fault else '?'})"
                                          "; the outputs stay safe"}
        self.drain.event("reset", {"cleared": fault, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "applied_at_sample": sample, "cleared": fault}

    def request_stop(self, reason):
        self.stop_reason = self.stop_reason or reason
        self.status[sh.STOP_REQUEST] = 1
        if self.notifier:
            self.notifier.stopping()

    def active_controller(self):
        return bank.NAMES[int(self.ctrl[0][bank.ACTIVE])]

    def telemetry_status(self):
        """The status as telemetry carries it: numbers and a few names, stamped with loop time."""
        st = self.status_dict()
        seq = int(self.status[sh.CYCLES]) - 1
        t = float(self.ring[seq % self.ring.shape[0], 0]) if seq >= 0 else 0.0
        keep = ("state", "controller", "rate_hz", "cycles", "overruns", "skipped", "dropped_log",
                "dropped_telemetry", "samples_logged", "lateness_us", "exec_us")
        out = {k: st[k] for k in keep}
        out["timestamp"] = t
        out["state_code"] = int(self.status[sh.STATE])
        return out

    def status_dict(self):
        st = self.status
        lat = sh.percentiles_us(self.timing[0])
        exe = sh.percentiles_us(self.timing[1])
        return {
            "state": sh.STATE_NAMES[int(st[sh.STATE])], "pid": self.pid, "version": __version__,
            "uptime_s": time.time() - self.started_at, "rate_hz": self.rate,
            "cycles": int(st[sh.CYCLES]), "overruns": int(st[sh.OVERRUNS]), "skipped": int(st[sh.SKIPPED]),
            "fault": self.fault_detail(),
            "lateness_us": {"p50": lat[0], "p99": lat[1], "p999": lat[2], "max": st[sh.LATE_MAX] / 1e3},
            "exec_us": {"p50": exe[0], "p99": exe[1], "p999": exe[2], "max": st[sh.EXEC_MAX] / 1e3},
            "samples_logged": self.drain.samples_logged, "dropped_log": self.drain.dropped,
            "log_error": str(self.drain.error) if self.drain.error else None,
            "dropped_telemetry": self.telemetry.dropped if self.telemetry else 0,
            "controller": self.active_controller(), "gains": self.config["controller"],
            "log_files": self.drain.files, "control_endpoint": self.control_endpoint,
            "telemetry_endpoint": self.telemetry.endpoint if self.telemetry else None,
            "realtime": self.features, "config": self.config_source,
            "t0_monotonic_ns": int(st[sh.T0_NS]),
        }

    # -- run ---------------------------------------------------------------------------
    def _loop_thread(self):
        if getattr(self, "_loop_cpu_mask", None):
            os.sched_setaffinity(0, self._loop_cpu_mask)       # back to the full mask, then pin
        self.features.update(rt_features.request_for_loop_thread(self.config["daemon"]))
        try:
            run_realtime(self.card.read_adc, self.card.write_dac, self.card.safe_output, bank.step,
                         self.card.device, self.io, self.ctrl, self.safety, self.buf, self.ring,
                         self.layout.timing.start,
                         self.status, self.mailbox, self.timing, self.params, timespec())
        except Exception as e:        # never leaves the stage powered on a Python error
            self.loop_error = e
            self.card.safe_output(self.card.device, 0.0)
            self.status[sh.STATE] = sh.FAULT

    def _keep_threads_off_the_loop_cpu(self):
        """The Python threads (created after this) stay off the CPU the loop pins itself to."""
        cpus = sorted(os.sched_getaffinity(0))
        cpu = self.config["daemon"]["cpu"]
        loop_cpu = cpus[-1] if cpu < 0 else cpu
        others = set(cpus) - {loop_cpu}
        if others:
            os.sched_setaffinity(0, others)
            self._loop_cpu_mask = set(cpus)
            self.features["other_threads"] = f"CPUs {sorted(others)}"

    def run(self, on_ready=None):
        """Run to the end; returns the exit status (0 stopped, 3 fault)."""
        self.lock.acquire()
        notifier = self.notifier = Notifier()
        try:
            compile_s = self._warm_up()
            if self.config["daemon"]["lock_memory"]:
                self.features["mlockall"] = rt_features.lock_memory()
            if self.config["daemon"]["rt_throttling"] == "disable":
                self.features["rt_throttling"], self._restore_throttling = rt_features.disable_throttling()
            else:
                self.features["rt_throttling"] = rt_features.describe_throttling()
            self.card = make_card(self.config)
            self.card.open()
            self.ctrl, self.safety, self.io, self.buf, self.layout = _loop_arrays(self.config, self.card)
            cap = int(self.config["daemon"]["ring_seconds"] * self.rate)
            self.ring = np.zeros((cap, self.layout.width))
            self.ring[:, 1] = -1                       # no row is valid before it is written
            self.status, self.timing = sh.new_status(), sh.new_timing()
            self.mailbox = sh.new_mailbox(bank.G_END)
            max_cycles = int(round(self.duration_s * self.rate)) if self.duration_s else 0
            self.params = _params(self.config, max_cycles)      # after the throttling decision (spin)
            lg = self.config["log"]
            self.drain = LogDrain(self._open_log, self.ring, self.status, self.safety[1], lg["chunk_samples"],
                                  int(lg["rotate_mb"] * 1e6), lg["rotate_s"])
            self.drain.event("config", {"warm_up_s": round(compile_s, 3), "controller": self.active_controller()})
            self.context = zmq.Context()
            self.control = ControlServer(self.context, self.control_endpoint, self)
            path = runtime_dir.ipc_path(self.control_endpoint)
            if path:
                os.chmod(path, 0o600)
            self.telemetry = None
            if self.config["telemetry"]["enabled"]:
                offsets = {k: bank.S_BOUNDS[k] for k in range(1, len(bank.MODULES))}
                bridge = None
                fox = self.config["foxglove"]
                if fox["enabled"]:
                    from maglevd.net.foxglove_bridge import FoxgloveBridge
                    bridge = FoxgloveBridge(fox["host"], fox["port"], fox["allow_remote"])
                    self.features["foxglove"] = f"ws://{fox['host']}:{bridge.port}"
                self.telemetry = TelemetryPublisher(self.context, self.config, self.ring, self.layout, self.status,
                                                    self.rate, offsets, self.telemetry_status, bridge)
            self._keep_threads_off_the_loop_cpu()
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda signum, frame: self.request_stop(signal.Signals(signum).name))
            self.drain.start()
            self.control.start()
            if self.telemetry:
                self.telemetry.start()
            loop = threading.Thread(target=self._loop_thread, name="maglevd-loop", daemon=True)
            loop.start()
            while int(self.status[sh.STATE]) < sh.RUNNING and loop.is_alive():
                time.sleep(0.001)
            pinger = None
            interval = watchdog_interval_s()
            if interval:
                last = [-1]

                def fresh():
                    now = int(self.status[sh.CYCLES])
                    ok = now != last[0] and int(self.status[sh.STATE]) == sh.RUNNING
                    last[0] = now
                    return ok
                pinger = WatchdogPinger(notifier, interval, fresh)
                pinger.start()
            notifier.ready(status=f"running at {self.rate:.0f} Hz, controller {self.active_controller()}")
            self.drain.event("realtime", self.features)
            if on_ready:
                on_ready(self)
            while loop.is_alive():
                loop.join(0.1)
            notifier.stopping()          # (again, if a stop request already said so)
            if pinger:
                pinger.stop()
            faulted = int(self.safety[1][S_LATCH]) != 0
            detail = {"reason": self.stop_reason or "duration", "fault": self.fault_detail(),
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
            return 3 if faulted else 0
        finally:
            rt_features.restore_throttling(self._restore_throttling)
            notifier.close()
            self.lock.release()
