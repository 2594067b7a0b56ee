"""The sample log: loop rows -> MCAP chunks, on a background thread.

`SampleLog` owns an McapLogWriter with the maglevd channels registered
(maglevd.log_format).  `submit(rows)` hands a block of loop rows to a writer
thread; encoding, compression (which releases the GIL) and the file write run
there while the compiled loop (nogil) computes the next block on the other
core.  Blocks are written in the order submitted; `close()` drains the queue
and finishes the file.  A write error is re-raised on the next submit/close.
"""
import queue
import threading

import numpy as np

from maglevd import __version__
from maglevd.log_format import (
    EVENT_SCHEMA, FORMAT_VERSION, TRUTH_MESSAGE, controller_columns, controller_message, controller_topic,
    log_time_ns, sample_columns, sample_message, truth_columns,
)
from maglevd.mcap_log.writer import McapLogWriter


class SampleLog:
    def __init__(self, path, layout, channels, rate_hz, with_truth, controller=None, compression="zstd",
                 queue_blocks=4):
        """controller: (name, STATE layout) to log its state on /maglev/controller/<name>, or None."""
        self.layout = layout
        self.rate_hz = rate_hz
        self.writer = McapLogWriter(path, compression=compression, library=f"maglevd {__version__}",
                                    profile="maglevd")
        self.ch_sample = self.writer.register_proto("/maglev/sample", sample_message(channels.n_adc, channels.n_dac))
        self.ch_truth = self.writer.register_proto("/sim/truth", TRUTH_MESSAGE) if with_truth else None
        self.controller = controller
        self.ch_controller = None
        if controller is not None:
            name, state_layout = controller
            self.ch_controller = self.writer.register_proto(controller_topic(name),
                                                            controller_message(name, state_layout))
        self.ch_event = self.writer.register_json("/maglev/event", "maglevd.Event", EVENT_SCHEMA)
        self.samples_written = 0
        self._lock = threading.Lock()       # the writer is used by both threads
        self._queue = queue.Queue(maxsize=queue_blocks)
        self._error = None
        self._thread = threading.Thread(target=self._run, name="maglevd-log", daemon=True)
        self._thread.start()

    # -- metadata and events (any thread) ------------------------------------
    def add_config(self, config_yaml, derived_text):
        with self._lock:
            self.writer.add_metadata("maglevd.config", {"yaml": config_yaml, "format_version": FORMAT_VERSION,
                                                        "maglevd_version": __version__})
            if derived_text:
                self.writer.add_metadata("maglevd.derived", derived_text)
            self.writer.add_attachment("config.yaml", "application/yaml", config_yaml.encode())

    def event(self, t, kind, detail):
        """An event at loop time t (s) on /maglev/event."""
        with self._lock:
            self.writer.write_json(self.ch_event, int(log_time_ns([round(t * self.rate_hz)], self.rate_hz)[0]),
                                   {"t": float(t), "kind": kind, "detail": detail})

    # -- sample blocks --------------------------------------------------------
    def submit(self, rows):
        """Queue a block of rows (the caller must not reuse the array)."""
        self._raise_if_failed()
        self._queue.put(rows)

    def _run(self):
        while True:
            rows = self._queue.get()
            if rows is None:
                return
            if self._error is not None:
                continue
            try:
                cols = {self.ch_sample: sample_columns(rows, self.layout)}
                if self.ch_truth is not None:
                    cols[self.ch_truth] = truth_columns(rows, self.layout)
                if self.ch_controller is not None:
                    cols[self.ch_controller] = controller_columns(rows, self.layout, self.controller[1])
                t_ns = log_time_ns(rows[:, 1].astype(np.int64), self.rate_hz)
                with self._lock:
                    self.writer.write_block(t_ns, cols)
                self.samples_written += rows.shape[0]
            except Exception as e:     # re-raised in the submitting thread
                self._error = e

    def _raise_if_failed(self):
        if self._error is not None:
            raise self._error

    def close(self):
        """Write every queued block, then the summary and footer."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        with self._lock:
            self.writer.close()
        self._raise_if_failed()
