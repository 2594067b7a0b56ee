"""The daemon's logger: drains the sample ring into MCAP, rotates files, logs
lifecycle events.

It reads rows the loop has published (status[CYCLES]) and hands them to a
SampleLog (which encodes and writes on its own thread).  Rows the loop
overwrote before they were read are counted as dropped, never written torn:
after copying, each row's seq is checked against the one expected.
"""
import json
import threading
import time

import numpy as np

from maglevd.rt.shared import CYCLES, FAULT, STATE, STATE_NAMES
from maglevd.safety import faults


class LogDrain(threading.Thread):
    def __init__(self, open_log, ring, status, safety_state, block_rows, rotate_bytes=0, rotate_s=0.0):
        """open_log(part) -> SampleLog for file number `part` (0, 1, ...)."""
        super().__init__(name="maglevd-logger", daemon=True)
        self.open_log, self.ring, self.status = open_log, ring, status
        self.safety_state = safety_state
        self.block_rows = block_rows
        self.rotate_bytes, self.rotate_s = rotate_bytes, rotate_s
        self.part = 0
        self.log = open_log(0)
        self.files = [self.log.path]
        self.opened_at = time.monotonic()
        self.read = int(status[CYCLES])
        self.samples_logged = 0
        self.dropped = 0
        self.last_t = 0.0
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self._state = None
        self.error = None

    # -- events from any thread --------------------------------------------------
    def event(self, kind, detail, t=None):
        if self.error is not None:
            return
        with self._lock:
            self.log.event(self.last_t if t is None else t, kind, detail if isinstance(detail, str)
                           else json.dumps(detail))

    # -- the thread ------------------------------------------------------------------
    def _drain_once(self):
        cap = self.ring.shape[0]
        head = int(self.status[CYCLES])
        behind = head - self.read
        if behind > cap:
            self.dropped += behind - cap
            self.read = head - cap
            behind = cap
        if behind <= 0:
            return 0
        k = min(behind, self.block_rows)
        idx = (self.read + np.arange(k)) % cap
        rows = self.ring[idx]                                  # a copy (fancy indexing)
        good = rows[:, 1] == self.read + np.arange(k)          # overwritten while copying?
        if not good.all():
            first_bad = int(np.argmin(good))
            self.dropped += k - first_bad
            rows = rows[:first_bad]
            self.read += k
        else:
            self.read += k
        if len(rows):
            self.last_t = float(rows[-1, 0])
            if self.error is not None:              # logging has failed: count, do not write
                self.dropped += len(rows)
                return k
            try:
                with self._lock:
                    self.log.submit(rows)
                self.samples_logged += len(rows)
            except Exception as e:                  # a full disk, a write error: logging stops, control does not
                self._log_failed(e, len(rows))
        return k

    def _log_failed(self, error, rows_lost):
        self.error = error
        self.dropped += rows_lost
        import sys
        print(f"maglevd: logging stopped: {error}; the loop keeps controlling, samples are counted as dropped",
              file=sys.stderr, flush=True)

    def _watch_state(self):
        state = int(self.status[STATE])
        if state != self._state:
            detail = {"state": STATE_NAMES[state]}
            fault = faults.describe(self.safety_state) if state == FAULT else None
            t = None
            if fault:                           # name the cause, at the sample that tripped
                detail.update(fault)
                row = self.ring[fault["sample"] % self.ring.shape[0]]
                t = float(row[0]) if int(row[1]) == fault["sample"] else None
            self.event("fault" if state == FAULT else "state", detail, t=t)
            self._state = state

    def _maybe_rotate(self):
        too_big = self.rotate_bytes and self.log.bytes_written >= self.rotate_bytes
        too_old = self.rotate_s and time.monotonic() - self.opened_at >= self.rotate_s
        if not (too_big or too_old):
            return
        with self._lock:
            old = self.log
            self.part += 1
            self.log = self.open_log(self.part)
            self.files.append(self.log.path)
            self.opened_at = time.monotonic()
        old.event(self.last_t, "rotate", json.dumps({"next": self.log.path}))
        old.close()

    def run(self):
        while True:
            try:
                if self.error is None:
                    self._watch_state()
                n = self._drain_once()
                if self.error is None:
                    self._maybe_rotate()
            except Exception as e:       # reported by the daemon; the loop keeps controlling
                if self.error is None:
                    self._log_failed(e, 0)
                n = 0
            if self._halt.is_set() and int(self.status[CYCLES]) <= self.read:
                break
            if n < self.block_rows:
                time.sleep(0.01)

    def stop(self):
        """Drain what is left, then return (call join())."""
        self._halt.set()

    def close(self):
        """Finish the file; after a write error, keep what is on disk (its complete
        chunks stay readable, `maglevd recover` rebuilds them)."""
        try:
            if self.error is None:
                self._watch_state()
            with self._lock:
                self.log.close()
        except Exception as e:
            if self.error is None:
                self._log_failed(e, 0)
