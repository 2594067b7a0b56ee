"""A one-line progress bar on a terminal (stderr); silent otherwise."""
import sys
import time


class Progress:
    def __init__(self, total_s, label="sim", stream=sys.stderr):
        self.total_s = total_s
        self.label = label
        self.stream = stream
        self.enabled = stream.isatty()
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, done_s, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        frac = min(1.0, done_s / self.total_s) if self.total_s > 0 else 1.0
        wall = now - self.t0
        speed = done_s / wall if wall > 0 else 0.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  {done_s:.2f}/{self.total_s:.2f} s  {speed:6.1f}x real time")
        self.stream.flush()

    def close(self, done_s):
        if self.enabled:
            self.update(done_s, force=True)
            self.stream.write("\n")
