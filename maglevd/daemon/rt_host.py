"""Real-time features for the loop thread: SCHED_FIFO, CPU affinity, mlockall.

Each is asked for and, where refused, reported plainly: the daemon then runs
degraded rather than failing.  Call from the thread that will run the loop
(scheduling policy and affinity are per thread on Linux).
"""
import ctypes
import ctypes.util
import os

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
    available = sorted(os.sched_getaffinity(0))
    if cpu < 0:
        cpu = available[-1]
    try:
        os.sched_setaffinity(0, {cpu})
        return f"granted (CPU {cpu})"
    except OSError as e:
        return f"refused: CPU {cpu}: {e.strerror or e}"


def request_for_loop_thread(daemon_config):
    """Features the loop thread got, {name: 'granted ...' or 'refused: why'}."""
    return {"sched_fifo": set_fifo(daemon_config["priority"]), "cpu_affinity": pin_cpu(daemon_config["cpu"])}


def rt_throttling():
    """The kernel's RT throttling: (runtime_us, period_us), runtime -1 when off.

    With it on (the default 950000 / 1000000), a SCHED_FIFO thread that keeps
    its CPU busy is stopped for the rest of each period: tens of ms a second."""
    try:
        with open("/proc/sys/kernel/sched_rt_runtime_us") as f:
            runtime = int(f.read())
        with open("/proc/sys/kernel/sched_rt_period_us") as f:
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


THROTTLE_PATH = "/proc/sys/kernel/sched_rt_runtime_us"


def disable_throttling():
    """Turn the kernel's RT throttling off (root only); returns (outcome, value to restore or None)."""
    runtime, _ = rt_throttling()
    if runtime is None:
        return "unknown (no /proc/sys/kernel/sched_rt_runtime_us)", None
    if runtime < 0:
        return "off", None
    try:
        with open(THROTTLE_PATH, "w") as f:
            f.write("-1")
        return f"turned off for this run (was {runtime} us)", runtime
    except OSError as e:
        return f"refused: {e.strerror}; " + describe_throttling(), None


def restore_throttling(value):
    if value is None:
        return
    try:
        with open(THROTTLE_PATH, "w") as f:
            f.write(str(value))
    except OSError:
        pass
