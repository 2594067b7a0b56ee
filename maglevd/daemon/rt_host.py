"""Real-time features for the loop thread: SCHED_FIFO, CPU affinity, mlockall.

Each is asked for and, where refused, reported plainly: the daemon then runs
degraded rather than failing.  Call from the thread that will run the loop
(scheduling policy and affinity are per thread on Linux).  The kernel's RT
throttling is one host-wide sysctl: turning it off is reference-counted across
every maglevd on the host (disable_throttling / restore_throttling).
"""
import ctypes
import ctypes.util
import fcntl
import os

from maglevd.daemon import host_lock

MCL_CURRENT, MCL_FUTURE = 1, 2


M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_ARENA_MAX = -1, -3, -8       # glibc mallopt parameters
MMAP_THRESHOLD_BYTES = 128 * 1024


def tune_malloc():
    """Make every allocation over 128 KiB its own mmap, returned to the system by
    munmap when freed.  glibc otherwise raises its mmap threshold as large blocks
    are freed (up to 32 MiB) and serves the logger's temporary arrays from its
    arenas, returning freed pages with madvise(MADV_DONTNEED) -- which does
    nothing to pages locked by mlockall(MCL_FUTURE), so every peak stays
    resident for good.  Fixing the threshold also stops glibc from adjusting it;
    two arenas are enough for a loop thread and a few Python threads."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        ok = all(libc.mallopt(p, v) == 1 for p, v in ((M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
                                                       (M_TRIM_THRESHOLD, 4 * MMAP_THRESHOLD_BYTES),
                                                       (M_ARENA_MAX, 2)))
    except (OSError, AttributeError):
        return "refused: no glibc mallopt"
    return f"granted (mmap above {MMAP_THRESHOLD_BYTES // 1024} KiB, 2 arenas)" if ok else "refused: mallopt"


def lock_memory():
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        return f"refused: mlockall: {os.strerror(ctypes.get_errno())}"
    return "granted"


def set_fifo(priority):
    if priority == 0:
        return "not requested (daemon.priority: 0)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"granted (SCHED_FIFO {priority})"
    except (PermissionError, OSError) as e:
        return f"refused: SCHED_FIFO {priority}: {e.strerror or e}"


def pin_cpu(cpu):
    cpu = host_lock.loop_cpu(cpu)
    try:
        os.sched_setaffinity(0, {cpu})
        return f"granted (CPU {cpu})"
    except OSError as e:
        return f"refused: CPU {cpu}: {e.strerror or e}"


def request_for_loop_thread(daemon_config):
    """Features the loop thread got, {name: 'granted ...' or 'refused: why'}."""
    return {"sched_fifo": set_fifo(daemon_config["priority"]), "cpu_affinity": pin_cpu(daemon_config["cpu"])}


THROTTLE_PATH = "/proc/sys/kernel/sched_rt_runtime_us"     # module-level so tests can point them at temp files
PERIOD_PATH = "/proc/sys/kernel/sched_rt_period_us"


def rt_throttling():
    """The kernel's RT throttling: (runtime_us, period_us), runtime -1 when off.

    With it on (the default 950000 / 1000000), a SCHED_FIFO thread that keeps
    its CPU busy is stopped for the rest of each period: tens of ms a second."""
    try:
        with open(THROTTLE_PATH) as f:
            runtime = int(f.read())
        with open(PERIOD_PATH) as f:
            period = int(f.read())
        return runtime, period
    except (OSError, ValueError):
        return None, None


def describe_throttling():
    runtime, period = rt_throttling()
    if runtime is None:
        return "unknown"
    if runtime < 0:
        return "off"
    return (f"on ({runtime}/{period} us): a busy SCHED_FIFO loop is stopped for up to "
            f"{(period - runtime) / 1000:.0f} ms a second; set kernel.sched_rt_runtime_us=-1 (README)")


# -- RT throttling shared by every maglevd on the host ----------------------------------
# The sysctl is one host-wide setting, so "off for this run" is reference-counted in
# host_lock.host_dir(): the first instance to turn it off records the original value
# (rt-throttling.original); every instance that needs it off keeps a holder file
# (rt-throttling.holder-<pid>-<n>) flock'ed for its lifetime, so a killed instance
# stops holding; the last holder out writes the original back.  Every step runs
# under rt-throttling.lock.

def _write_sysctl(value):
    with open(THROTTLE_PATH, "w") as f:
        f.write(str(value))


class _Mutex:
    """The host directory's rt-throttling.lock, held for one read-modify-write."""

    def __init__(self, directory):
        self.directory = directory
        self.original_path = os.path.join(directory, "rt-throttling.original")

    def __enter__(self):
        self.fd = os.open(os.path.join(self.directory, "rt-throttling.lock"), os.O_RDWR | os.O_CREAT, 0o600)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        os.close(self.fd)

    def original(self):
        """The recorded original runtime_us, or None."""
        try:
            with open(self.original_path) as f:
                return int(f.read())
        except (OSError, ValueError):
            return None

    def record(self, value):
        """Record (int) or forget (None) the original runtime_us."""
        if value is None:
            if os.path.exists(self.original_path):
                os.unlink(self.original_path)
            return
        with open(self.original_path, "w") as f:
            f.write(f"{value}\n")

    def live_holders(self):
        """Pids of the holder files whose owners are alive (their flock is held);
        the files of dead holders are removed."""
        pids = []
        for name in sorted(os.listdir(self.directory)):
            path = os.path.join(self.directory, name)
            if not name.startswith("rt-throttling.holder-"):
                continue
            fd = os.open(path, os.O_RDONLY)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                os.unlink(path)
            except BlockingIOError:
                pids.append(int(name.split("-")[2]))
            finally:
                os.close(fd)
        return pids


class ThrottlingHold:
    """This instance's share of "RT throttling off": a flock'ed holder file.
    Give it to restore_throttling() (a process that dies drops it by itself)."""
    _count = 0

    def __init__(self, directory, original):
        ThrottlingHold._count += 1
        self.directory, self.original = directory, original
        self.path = os.path.join(directory, f"rt-throttling.holder-{os.getpid()}-{ThrottlingHold._count}")
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o600)
        fcntl.flock(self.fd, fcntl.LOCK_EX)


def disable_throttling(directory=None):
    """Turn the kernel's RT throttling off for this run (root only), shared with
    every maglevd on the host; returns (outcome, hold), hold None when this
    instance has nothing to restore (unknown, refused, or off by the host's own
    setting).  At start, a recorded original with no live holder means the
    instances that turned it off were killed: this one adopts that original and
    restores it when it exits."""
    runtime, _ = rt_throttling()
    if runtime is None:
        return f"unknown (no {THROTTLE_PATH})", None
    with _Mutex(directory or host_lock.host_dir()) as m:
        others, original = m.live_holders(), m.original()
        if original is not None and not others and runtime >= 0:
            original = None                 # stale record, but the host is already back on
        if original is None:
            if runtime < 0:
                return "off", None          # the host's own setting: not ours to restore
            original = runtime
        if runtime >= 0:
            try:
                _write_sysctl(-1)
            except OSError as e:
                return f"refused: {e.strerror}; " + describe_throttling(), None
        m.record(original)
        hold = ThrottlingHold(m.directory, original)
    if others:
        return (f"off, shared with maglevd pid {', '.join(map(str, others))} "
                f"({original} us restored by the last one out)"), hold
    if runtime < 0:
        return (f"off: left off by a maglevd that was killed (stale state); "
                f"{original} us restored when this one exits"), hold
    return f"turned off for this run (was {runtime} us)", hold


def restore_throttling(hold):
    """Give up this instance's hold (None: nothing to do); the last live holder
    writes the original value back.  Returns what happened, or None."""
    if hold is None or hold.fd is None:
        return None
    with _Mutex(hold.directory) as m:
        os.unlink(hold.path)
        os.close(hold.fd)
        hold.fd = None
        others = m.live_holders()
        if others:
            return f"left off for maglevd pid {', '.join(map(str, others))}"
        original = m.original()
        return _put_back(m, hold.original if original is None else original)


def _put_back(m, original):
    try:
        _write_sysctl(original)
    except OSError as e:
        return f"could not restore {original} us: {e.strerror}"
    m.record(None)
    return f"restored ({original} us)"


def recover_throttling(directory=None):
    """For an instance that keeps RT throttling (daemon.rt_throttling: keep): if
    killed instances left it off (a recorded original, no live holder), write the
    original back.  Returns what was done, or None when nothing was stale."""
    with _Mutex(directory or host_lock.host_dir()) as m:
        original = m.original()
        if original is None or m.live_holders():
            return None
        if (rt_throttling()[0] or 0) >= 0:
            m.record(None)
            return None
        return "stale state left by a killed maglevd: " + _put_back(m, original)
