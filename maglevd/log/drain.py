"""The daemon's logger: drains the sample ring into MCAP, rotates files, logs
lifecycle events.

It copies rows the loop has published (status[CYCLES]) into the SampleLog's
preallocated blocks and submits a block when it is full (one MCAP chunk of
`log.chunk_samples` rows) or FLUSH_S after its first row; the SampleLog
encodes and writes on its own thread.  Nothing is allocated per block.

Back-pressure: the ring (daemon.ring_seconds) absorbs a writer that falls
behind; when no block is free the drain waits for one, and rows the loop
overwrote before they were copied are counted as dropped, never written torn
(after copying, each row's seq is checked against the one expected).
Telemetry never holds the logger up: it reads the ring on its own and drops
first (its own count, under its send high-water mark).
"""
import json
import sys
import threading
import time

import numpy as np

from maglevd.log.retention import RESUME_FACTOR, enforce, free_bytes
from maglevd.rt.shared import CYCLES, FAULT, STATE, STATE_NAMES
from maglevd.safety import faults


FLUSH_S = 0.5           # a partly filled block is submitted after this long


class LogDrain(threading.Thread):
    def __init__(self, open_log, ring, status, safety_state, block_rows, rotate_bytes=0, rotate_s=0.0,
                 limits=None):
        """open_log(part) -> SampleLog for file number `part` (0, 1, ...); limits:
        maglevd.log.retention.LogLimits (retention and the disk-free floor), or None."""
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
        self.limits = limits
        self.paused = False             # below the disk-free floor: samples are not written
        self.paused_samples = 0         # counted apart from drops: a policy, not a loss
        self.deleted = []               # files retention removed
        self._next_check = 0.0
        self._block = None              # the block being filled, its fill and when it started
        self._fill = 0
        self._block_t0 = 0.0

    # -- events from any thread --------------------------------------------------
    def event(self, kind, detail, t=None):
        if self.error is not None:
            return
        with self._lock:
            self.log.event(self.last_t if t is None else t, kind, detail if isinstance(detail, str)
                           else json.dumps(detail))

    # -- the thread ------------------------------------------------------------------
    def _drain_once(self):
        """Copy what the loop published since the last call into the current block;
        returns the number of rows taken from the ring."""
        cap = self.ring.shape[0]
        head = int(self.status[CYCLES])
        behind = head - self.read
        if behind > cap:
            self.dropped += behind - cap
            self.read = head - cap
            behind = cap
        if behind <= 0:
            self._submit_if_due()
            return 0
        if self.error is not None:                  # logging has failed: count, do not write
            self.dropped += behind
            self.read = head
            return behind
        if self.paused:                             # below the disk-free floor
            self.paused_samples += behind
            self.read = head
            return behind
        if self._block is None:
            self._block = self.log.block(timeout=0.05)
            if self._block is None:                 # the writer is behind: the ring waits
                return 0
            self._fill, self._block_t0 = 0, time.monotonic()
        k = min(behind, self._block.shape[0] - self._fill)
        out = self._block[self._fill:self._fill + k]
        start = self.read % cap
        first = min(k, cap - start)                 # the ring may wrap inside the copy
        out[:first] = self.ring[start:start + first]
        out[first:] = self.ring[:k - first]
        good = out[:, 1] == self.read + np.arange(k)       # overwritten while copying?
        if not good.all():
            first_bad = int(np.argmin(good))
            self.dropped += k - first_bad
            k_good = first_bad
        else:
            k_good = k
        self.read += k
        if k_good:
            self.last_t = float(out[k_good - 1, 0])
            self._fill += k_good
        self._submit_if_due(force=k_good < k)
        return k

    def _submit_if_due(self, force=False):
        """Submit the current block when full, FLUSH_S old, or (force) before a gap."""
        if self._block is None or self._fill == 0:
            return
        full = self._fill == self._block.shape[0]
        if not (full or force or time.monotonic() - self._block_t0 >= FLUSH_S):
            return
        block, n = self._block, self._fill
        self._block, self._fill = None, 0
        try:
            with self._lock:
                self.log.submit(block, n)
            self.samples_logged += n
        except Exception as e:                      # a full disk, a write error: logging stops, control does not
            self._log_failed(e, n)

    def _log_failed(self, error, rows_lost):
        self.error = error
        self.dropped += rows_lost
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
        self._submit_if_due(force=True)            # the old file gets every row read so far
        with self._lock:
            old = self.log
            self.part += 1
            self.log = self.open_log(self.part)
            self.files.append(self.log.path)
            self.opened_at = time.monotonic()
        old.event(self.last_t, "rotate", json.dumps({"next": self.log.path}))
        old.close()

    def _check_disk(self):
        """Every second: retention, and pause or resume at the disk-free floor."""
        now = time.monotonic()
        if self.limits is None or now < self._next_check:
            return
        self._next_check = now + 1.0
        lim = self.limits
        if lim.keep_files or lim.max_total_bytes:
            gone = enforce(lim.log_path, self.log.path, lim.keep_files, lim.max_total_bytes)
            if gone:
                self.deleted += gone
                self.event("log_deleted", {"files": gone})
        if not lim.min_free_bytes:
            return
        free = free_bytes(self.log.path)
        if not self.paused and free < lim.min_free_bytes:
            self._submit_if_due(force=True)
            self.paused = True
            self.event("log_paused", {"free_bytes": free, "floor_bytes": lim.min_free_bytes})
            print(f"maglevd: logging paused: {free / 1e6:.0f} MB free on the log's disk, below "
                  f"log.min_free_mb; it resumes by itself", file=sys.stderr, flush=True)
        elif self.paused and free > RESUME_FACTOR * lim.min_free_bytes:
            self.paused = False
            self.event("log_resumed", {"free_bytes": free, "paused_samples": self.paused_samples})
            print("maglevd: logging resumed", file=sys.stderr, flush=True)

    def run(self):
        while True:
            try:
                if self.error is None:
                    self._watch_state()
                n = self._drain_once()
                if self.error is None:
                    self._maybe_rotate()
                    self._check_disk()
            except Exception as e:       # reported by the daemon; the loop keeps controlling
                if self.error is None:
                    self._log_failed(e, 0)
                n = 0
            if self._halt.is_set() and int(self.status[CYCLES]) <= self.read:
                self._submit_if_due(force=True)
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
