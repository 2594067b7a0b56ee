"""What the control endpoint (maglevd.net.control_server) can ask the running
daemon: set_gains, switch, reset, stop, status.  Every change reaches the loop
through the mailbox (maglevd.rt.shared), applied at a cycle boundary, and is
recorded as an event in the log with the sample it took effect at.
"""
import copy
import threading
import time

from maglevd.config.loader import ConfigError, apply_override, check_relations
from maglevd.controllers import bank
from maglevd.controllers.table import NAMES, resolve, switch_names
from maglevd.daemon.status import status_dict
from maglevd.rt import shared as sh
from maglevd.safety import faults


class ControlApi:
    def __init__(self, daemon):
        """daemon: the running maglevd.daemon.lifecycle.Daemon (its arrays, drain, config)."""
        self.d = daemon
        self.pid = daemon.pid
        self._lock = threading.Lock()
        self._seq = 0

    def _post(self, kind, index, data, require_running=True):
        """Publish a mailbox command and wait for the loop to apply it; returns the
        sample it was applied before, or None if the loop is not cycling."""
        status = self.d.status
        with self._lock:
            mb = self.d.mailbox
            n = len(data)
            mb[sh.MB_DATA:sh.MB_DATA + n] = data
            mb[sh.MB_KIND], mb[sh.MB_INDEX], mb[sh.MB_LEN] = kind, index, n
            self._seq += 1
            mb[sh.MB_SEQ] = self._seq                  # published last
            deadline = time.monotonic() + 2.0
            while int(status[sh.APPLIED]) != self._seq:
                state = int(status[sh.STATE])
                cycling = state in (sh.RUNNING, sh.FAULT)          # a faulted loop still cycles
                if not cycling or (require_running and state != sh.RUNNING) or time.monotonic() > deadline:
                    return None
                time.sleep(0.0005)
            return int(status[sh.APPLIED_SAMPLE])

    def _sample_time(self, seq):
        """The time (s) of sample seq, read from the ring once the loop has written it."""
        ring = self.d.ring
        deadline = time.monotonic() + 1.0
        row = ring[seq % ring.shape[0]]
        while int(row[1]) != seq and time.monotonic() < deadline:
            time.sleep(0.0005)
        return float(row[0]) if int(row[1]) == seq else seq / self.d.rate

    def set_gains(self, values):
        new = copy.deepcopy(self.d.config)
        for key, value in values.items():
            if not key.startswith("controller."):
                return {"ok": False, "error": f"{key}: only controller.* keys change live"}
            if key in ("controller.type", "controller.partition"):
                return {"ok": False, "error": f"{key}: use 'maglevd switch' to change the controller"}
            try:
                apply_override(new, key, value, "set_gains")
            except ConfigError as e:
                return {"ok": False, "error": str(e)}
        try:
            check_relations(new, "set_gains")          # the checks across keys, as a config file gets
        except ConfigError as e:
            return {"ok": False, "error": str(e)}
        gains, _ = bank.make_bank_arrays(new, active=self.d.active_index())
        # CMD_GAINS writes from gains[2]: the active and pending slots stay the loop's own
        sample = self._post(sh.CMD_GAINS, 0, gains[2:], require_running=False)
        if sample is None:
            return {"ok": False, "error": "the loop is not cycling (stopping or stopped); gains unchanged"}
        self.d.config = new
        self.d.drain.event("gains", {"values": values, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "applied_at_sample": sample}

    def switch(self, name):
        index = resolve(name, self.d.config["controller"])
        if index is None:
            return {"ok": False, "error": f"unknown controller {name!r}; expected one of {', '.join(switch_names())}"}
        target = NAMES[index]
        # allowed while faulted: the outputs stay safe; it chooses what runs after a reset
        sample = self._post(sh.CMD_SWITCH, index, [], require_running=False)
        if sample is None:
            return {"ok": False, "error": "the loop is not cycling (stopping or stopped); controller unchanged"}
        self.d.config["controller"].update(bank.CONTROLLERS[index].selected_by)
        self.d.drain.event("switch", {"controller": target, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "controller": target, "applied_at_sample": sample}

    def reset(self):
        if int(self.d.status[sh.STATE]) != sh.FAULT:
            return {"ok": True, "detail": "no fault to reset"}
        fault = faults.describe(self.d.loop.safety[1])
        _, fresh = bank.make_bank_arrays(self.d.config, active=self.d.active_index())
        sample = self._post(sh.CMD_RESET, 0, fresh, require_running=False)
        if sample is None or int(self.d.status[sh.RESET_REFUSED]):
            return {"ok": False, "error": f"the cause of the fault is still present ({fault['cause'] if fault else '?'})"
                                          "; the outputs stay safe"}
        self.d.drain.event("reset", {"cleared": fault, "sample": sample}, t=self._sample_time(sample))
        return {"ok": True, "applied_at_sample": sample, "cleared": fault}

    def hold_off(self, seconds):
        """Hold the range, stuck and travel checks off for `seconds` (the daemon's park:
        the carrier is steered onto a stop, where they would trip); None if not running."""
        samples = round(seconds * self.d.rate)
        sample = self._post(sh.CMD_HOLD_OFF, 0, [samples])
        if sample is not None:                   # verify replays it
            self.d.drain.event("hold_off", {"samples": samples, "sample": sample}, t=self._sample_time(sample))
        return sample

    def request_stop(self, reason):
        self.d.request_stop(reason)

    def status_dict(self):
        return status_dict(self.d)
