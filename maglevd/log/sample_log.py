"""The sample log: loop rows -> MCAP chunks, on a background thread.

`SampleLog` owns an McapLogWriter with the maglevd channels registered
(maglevd.log.format).  Controllers: a list of LoggedController
(maglevd.rt.sample_row); with more
than one (the daemon's bank), each row's active controller index picks the
topic its state goes to, so a block is split where the controller switched.  `submit(rows)` hands a block of loop rows to a writer
thread; encoding, compression (which releases the GIL) and the file write run
there while the compiled loop (nogil) computes the next block on the other
core.  Blocks are written in the order submitted; `close()` drains the queue
and finishes the file.  A write error is re-raised on the next submit/close.
"""
import queue
import threading

import numpy as np

from maglevd import __version__
from maglevd.log.format import (
    EVENT_SCHEMA,
    FORMAT_VERSION,
    TIMING_MESSAGE,
    aux_columns,
    aux_message,
    controller_columns,
    controller_message,
    controller_topic,
    log_time_ns,
    sample_columns,
    sample_message,
    timing_columns,
)
from maglevd.log.mcap_writer import McapLogWriter
from maglevd.log.writer_nice import WriterNice


class SampleLog:
    def __init__(self, path, layout, channels, rate_hz, card=None, controllers=(), active_col=None,
                 with_timing=False, compression="zstd", queue_blocks=4, block_rows=2000, writer_nice=0):
        """card: the card (or its class) whose aux values are logged on its aux topic
        (hal.card), or None; active_col: index within the row's ctrl block of the
        active controller, or None when there is only one controller; block_rows:
        rows per preallocated block (one MCAP chunk each, `log.chunk_samples`);
        writer_nice: the writer thread's niceness while it keeps up (writer_nice.py)."""
        self.layout = layout
        self.rate_hz = rate_hz
        self.path = str(path)
        self.writer = McapLogWriter(path, compression=compression, library=f"maglevd {__version__}",
                                    profile="maglevd")
        self.ch_sample = self.writer.register_proto("/maglev/sample", sample_message(channels.n_adc, channels.n_dac))
        self.card = card if card is not None and card.aux_topic else None
        self.ch_aux = self.writer.register_proto(card.aux_topic, aux_message(card)) if self.card else None
        self.ch_timing = self.writer.register_proto("/maglev/timing", TIMING_MESSAGE) if with_timing else None
        self.controllers = [(c, self.writer.register_proto(controller_topic(c.name),
                                                           controller_message(c.name, c.state_layout)))
                            for c in controllers]
        self.active_col = active_col
        self.ch_event = self.writer.register_json("/maglev/event", "maglevd.Event", EVENT_SCHEMA)
        self.samples_written = 0
        self._lock = threading.Lock()       # the writer is used by both threads
        self._queue = queue.Queue(maxsize=queue_blocks + 2)
        # preallocated blocks, reused: nothing is allocated and freed per block, which
        # under mlockall would stay resident for good (glibc cannot return locked pages)
        self.block_rows = block_rows
        self._pool = [np.zeros((block_rows, layout.width)) for _ in range(queue_blocks + 2)]
        self._free = queue.Queue()
        for b in self._pool:
            self._free.put(b)
        self._error = None
        self.nice = WriterNice(writer_nice, boost_backlog=2)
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
            self.writer.write_json(self.ch_event, int(log_time_ns([t])[0]),
                                   {"t": float(t), "kind": kind, "detail": detail})

    # -- sample blocks --------------------------------------------------------
    def block(self, timeout=None):
        """A free preallocated block (block_rows rows) to fill and submit(block, n);
        None when none is free within timeout (the writer is behind)."""
        self._raise_if_failed()
        try:
            return self._free.get(timeout=timeout)
        except queue.Empty:
            return None

    def submit(self, rows, n=None):
        """Queue the first n rows of `rows` for writing.  A block from block() goes
        back to the pool once written; any other array must not be reused."""
        self._raise_if_failed()
        self._queue.put((rows, rows.shape[0] if n is None else n))

    def _run(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            self.nice.update(self._queue.qsize())
            rows, n = item
            try:
                if self._error is None and n:
                    for part in self._split_by_controller(rows[:n]):
                        self._write(part)
                    self.samples_written += n
            except Exception as e:     # re-raised in the submitting thread
                self._error = e
            finally:
                if any(rows is b for b in self._pool):
                    self._free.put(rows)

    def _split_by_controller(self, rows):
        if self.active_col is None or len(self.controllers) <= 1:
            return [rows]
        active = rows[:, self.layout.ctrl.start + self.active_col]
        cuts = np.flatnonzero(np.diff(active)) + 1
        return np.split(rows, cuts)

    def _write(self, rows):
        cols = {self.ch_sample: sample_columns(rows, self.layout)}
        if self.ch_aux is not None:
            cols[self.ch_aux] = aux_columns(rows, self.layout, self.card)
        if self.ch_timing is not None:
            cols[self.ch_timing] = timing_columns(rows, self.layout)
        active = None if self.active_col is None else int(rows[0, self.layout.ctrl.start + self.active_col])
        for c, channel in self.controllers:
            if active is None or c.index == active:
                cols[channel] = controller_columns(rows, self.layout, c.state_layout, c.offset)
        with self._lock:
            self.writer.write_block(log_time_ns(rows[:, 0]), cols)

    @property
    def bytes_written(self):
        return self.writer.bytes_written

    def _raise_if_failed(self):
        if self._error is not None:
            raise self._error

    def close(self):
        """Write every queued block, then the summary and footer."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._raise_if_failed()
        with self._lock:
            self.writer.close()
