"""The arrays the real-time loop shares with the Python threads around it.

Written by one side, read by the other, never locked:
  status   int64[N_STATUS]   loop -> Python: state, heartbeat, counters (Python
                             writes only STOP_REQUEST)
  mailbox  float64[...]      Python -> loop: a command, published by writing
                             MB_SEQ last; the loop applies it at the next cycle
                             boundary and echoes the seq in status[APPLIED]
  timing   int64[2, N_BINS]  loop -> Python: 1 us histograms of wake-up
                             lateness (row 0) and execution time (row 1)
  ring     float64[cap, w]   loop -> logger/telemetry: sample rows
                             (maglevd.rt.sample_row); status[CYCLES] counts rows
                             written; a reader that falls cap rows behind has
                             lost samples
  params   int64[N_PARAMS]   Python -> loop, fixed before start
"""
import mmap

import numpy as np

from maglevd.rt.array_layout import ArrayLayout

# lifecycle states (status[STATE]); names as status and /maglev/event show them
IDLE, ARMED, RUNNING, STOPPING, STOPPED, FAULT = range(6)
STATE_NAMES = ("idle", "armed", "running", "stopping", "stopped", "fault")

STATUS = ArrayLayout([
    ("state", 1),               # lifecycle state, above
    ("cycles", 1),              # rows written; publishes each row
    ("overruns", 1), ("consecutive", 1), ("skipped", 1),
    ("late_max", 1), ("exec_max", 1),                    # ns
    ("applied", 1),             # seq of the last mailbox command applied
    ("applied_sample", 1),      # the sample it was applied before
    ("fault_code", 1),
    ("stop_request", 1),        # the one field Python writes
    ("t0_ns", 1), ("last_wake_ns", 1),                   # CLOCK_MONOTONIC
    ("reset_refused", 1),       # 1 when the last reset found the cause still present
])
(STATE, CYCLES, OVERRUNS, CONSECUTIVE, SKIPPED, LATE_MAX, EXEC_MAX, APPLIED, APPLIED_SAMPLE, FAULT_CODE,
 STOP_REQUEST, T0_NS, LAST_WAKE_NS, RESET_REFUSED) = STATUS.offsets(*STATUS.names())
N_STATUS = STATUS.size

# fault codes and names: maglevd.safety.faults

MAILBOX = ArrayLayout([("seq", 1), ("kind", 1), ("index", 1), ("len", 1)])     # then len values of data
MB_SEQ, MB_KIND, MB_INDEX, MB_LEN = MAILBOX.offsets(*MAILBOX.names())
MB_DATA = MAILBOX.size
CMD_GAINS, CMD_SWITCH, CMD_RESET = 1, 2, 3
CMD_HOLD_OFF = 4        # data[0] samples in which range, stuck and travel are not checked (parking on a stop)

PARAMS = ArrayLayout([("period_ns", 1), ("spin_ns", 1), ("policy", 1), ("fault_after", 1), ("grace", 1),
                      ("max_cycles", 1),
                      ("notify_fd", 1),         # eventfd the loop wakes the telemetry with (-1: none)
                      ("notify_every", 1),      # ... every this many samples
                      ("one", 1)])              # the value written (1)
(P_PERIOD_NS, P_SPIN_NS, P_POLICY, P_FAULT_AFTER, P_GRACE, P_MAX_CYCLES, P_NOTIFY_FD, P_NOTIFY_EVERY,
 P_ONE) = PARAMS.offsets(*PARAMS.names())
N_PARAMS = PARAMS.size
POLICY_SKIP, POLICY_CATCH_UP = 0, 1

N_BINS = 2000          # 1 us bins; the last one collects everything beyond


def new_ring(rows, width):
    """The sample ring: float64[rows, width] in its own anonymous mapping, with
    transparent huge pages off (khugepaged collapsing pages of a 32 MB ring the
    loop writes into stalls it) and every page touched now, before the loop is
    armed, so that no page fault happens inside the loop.  seq (column 1) is -1:
    no row is valid before the loop writes it."""
    nbytes = max(rows * width * 8, mmap.PAGESIZE)
    m = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        m.madvise(mmap.MADV_NOHUGEPAGE)
    ring = np.frombuffer(m, dtype=np.float64, count=rows * width).reshape(rows, width)
    ring[:] = 0.0
    ring[:, 1] = -1
    return ring


def new_status():
    return np.zeros(N_STATUS, dtype=np.int64)


def new_mailbox(n_gains):
    return np.zeros(MB_DATA + n_gains)


def new_timing():
    return np.zeros((2, N_BINS), dtype=np.int64)


def percentiles_us(hist, qs=(50.0, 99.0, 99.9)):
    """Percentiles (us) from a 1 us histogram; NaN when empty."""
    total = hist.sum()
    if total == 0:
        return [float("nan")] * len(qs)
    cdf = np.cumsum(hist)
    return [float(np.searchsorted(cdf, q / 100.0 * total)) for q in qs]
