"""Whether this process may make a per-thread scheduling change (a policy, a
priority, a niceness and back), tried on a throwaway thread so the caller's
own thread is left as it was: CAP_SYS_NICE, RLIMIT_RTPRIO and RLIMIT_NICE decide."""
import threading


def permitted(change):
    """change(tid) tries the change on the calling thread (tid: its native id) and
    raises OSError where it is refused; returns whether it went through."""
    result = []

    def attempt():
        try:
            change(threading.get_native_id())
            result.append(True)
        except OSError:
            result.append(False)
    t = threading.Thread(target=attempt, name="maglevd-sched-probe")
    t.start()
    t.join()
    return result[0]
