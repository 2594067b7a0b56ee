"""Progress on a terminal (stderr), drawn by ``rich``.

Progress: simulated time (`maglevd sim`): label, bar, percentage, simulated seconds
done/total, speed in x real time, elapsed and ETA; silent off a terminal.
RunsProgress: a campaign's runs done/total, failures and ETA.
"""
import sys
import time

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.progress import Progress as _RichProgress

REDRAW_S = 0.1          # update() redraws at most this often unless forced


class Progress:
    """Progress of `total_s` simulated seconds: update(done_s) as it goes, close(done_s) at the end.

    Draws only when `stream` (default stderr) is a terminal and there is something to do
    (total_s > 0); otherwise every method is a no-op.
    """

    def __init__(self, total_s, label="sim", stream=None):
        self.total_s = total_s
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = _isatty(self.stream) and total_s > 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._bar = None
        if self.enabled:
            self._bar = _RichProgress(
                TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                TextColumn("{task.completed:.2f}/{task.total:.2f} s"),
                TextColumn("{task.fields[speed]:.1f}x real time"),
                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                console=Console(file=self.stream, highlight=False),
                auto_refresh=False,                            # no drawing thread: redrawn from update()
                redirect_stdout=False, redirect_stderr=False)  # stdout stays where the user sent it
            self._task = self._bar.add_task(label, total=total_s, speed=0.0)
            self._bar.start()

    def update(self, done_s, force=False):
        """Show `done_s` simulated seconds done (redrawn at most every REDRAW_S unless `force`)."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < REDRAW_S:
            return
        self._last = now
        wall = now - self.t0
        self._bar.update(self._task, completed=min(done_s, self.total_s), speed=done_s / wall if wall > 0 else 0.0)
        self._bar.refresh()

    def close(self, done_s):
        """Draw the final state and leave the bar on its own line."""
        if self.enabled:
            self.update(done_s, force=True)
            self._bar.stop()
            self.enabled = False


class RunsProgress:
    """Runs done of `total`, failures and ETA (`maglevd campaign`), on stderr: a bar on a
    terminal, a line per 10 % otherwise.  Call it with (done, failed) as runs finish."""

    def __init__(self, total, label):
        self.total, self.tty, self.last_decile = total, sys.stderr.isatty(), -1
        self.bar = None
        if self.tty:
            self.bar = _RichProgress(TextColumn(label), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("{task.fields[failed]} failed"), TextColumn("ETA"),
                                     TimeRemainingColumn(), console=Console(file=sys.stderr))
            self.task = self.bar.add_task(label, total=total, failed=0)
            self.bar.start()

    def __call__(self, done, failed):
        if self.bar:
            self.bar.update(self.task, completed=done, failed=failed)
        elif self.total and done * 10 // self.total > self.last_decile:
            self.last_decile = done * 10 // self.total
            print(f"maglevd campaign: {done}/{self.total} runs, {failed} failed", file=sys.stderr, flush=True)

    def close(self):
        if self.bar:
            self.bar.stop()
            self.bar = None


def _isatty(stream):
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
