"""The log writer thread's niceness.

The writer is the daemon's largest user of the non-loop CPU (about 14 % of a
core at 20 kHz, encoding and compressing chunks).  At nice 0 a telemetry
subscriber woken on the same CPU waits behind it for up to a scheduler slice
(the p99 of telemetry latency).  So the writer runs at `log.writer_nice` while it
keeps up, and goes back to nice 0 as soon as blocks queue up behind it: the log
never loses samples to make telemetry faster (the back-pressure order is in the
README: telemetry waits first, then drops past its HWM; the log drops last).
"""
import os
import threading

from maglevd.rt import thread_probe


def renice_permitted(nice):
    """Whether a thread of this process may go to `nice` and back to 0 (going back
    needs CAP_SYS_NICE or RLIMIT_NICE)."""
    def there_and_back(tid):
        os.setpriority(os.PRIO_PROCESS, tid, nice)
        os.setpriority(os.PRIO_PROCESS, tid, 0)
    return thread_probe.permitted(there_and_back)


class WriterNice:
    """Call update(backlog) in the writer thread before each block: nice `relaxed`
    while fewer than `boost_backlog` blocks wait, nice 0 otherwise.  relaxed = 0,
    or a process that could not come back to 0, leaves the thread alone."""

    def __init__(self, relaxed, boost_backlog):
        self.relaxed = relaxed if relaxed > 0 and renice_permitted(relaxed) else 0
        self.boost_backlog = boost_backlog
        self.boosts = 0             # times it went back to nice 0
        self._tid = None
        self._now = 0

    def update(self, backlog):
        if not self.relaxed:
            return
        if self._tid is None:
            self._tid = threading.get_native_id()
        want = 0 if backlog >= self.boost_backlog else self.relaxed
        if want != self._now:
            os.setpriority(os.PRIO_PROCESS, self._tid, want)
            self.boosts += want == 0
            self._now = want
