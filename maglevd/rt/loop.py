"""The real-time loop: the control cycle on absolute CLOCK_MONOTONIC deadlines.

One compiled function, run by one thread with the GIL released.  Each cycle:
wait for the deadline (sleep until spin_ns before it, then spin), apply a
pending mailbox command, run maglevd.rt.cycle.control_cycle into the next ring
row, record wake-up lateness and execution time, publish the row.  Overrun
policy: skip the missed deadlines (POLICY_SKIP) or run them back to back
(POLICY_CATCH_UP).  fault_after consecutive overruns, after `grace` cycles,
raise a fault.  Any fault (these, or the safety monitor's, maglevd.safety)
latches: the outputs stay at the safe state, the state is FAULT, and the loop
keeps cycling and monitoring until a reset finds the cause gone.  On stop the
card's safe output is driven before returning.
"""
from hal.kernel_jit import kernel_jit
from hal.rt_clock import monotonic_ns, sleep_until_ns
from maglevd.rt.cycle import closure_jit
from maglevd.rt.notify import notify
from maglevd.controllers.bank import ACTIVE, G_BOUNDS, PENDING
from maglevd.rt.shared import (
    APPLIED,
    APPLIED_SAMPLE,
    ARMED,
    CMD_GAINS,
    CMD_HOLD_OFF,
    CMD_RESET,
    CMD_SWITCH,
    CONSECUTIVE,
    CYCLES,
    EXEC_MAX,
    FAULT,
    FAULT_CODE,
    LAST_WAKE_NS,
    LATE_MAX,
    MB_DATA,
    MB_INDEX,
    MB_KIND,
    MB_LEN,
    MB_SEQ,
    N_BINS,
    OVERRUNS,
    P_FAULT_AFTER,
    P_GRACE,
    P_MAX_CYCLES,
    P_NOTIFY_EVERY,
    P_NOTIFY_FD,
    P_ONE,
    P_PERIOD_NS,
    P_POLICY,
    P_SPIN_NS,
    POLICY_SKIP,
    RESET_REFUSED,
    RUNNING,
    SKIPPED,
    STATE,
    STOP_REQUEST,
    STOPPED,
    STOPPING,
    T0_NS,
)
from maglevd.safety import faults
from maglevd.safety.monitor import S_HOLDOFF, latch, try_reset


@kernel_jit
def _apply_mailbox(mailbox, gains, state, safety, status, seq):
    kind = int(mailbox[MB_KIND])
    index = int(mailbox[MB_INDEX])
    if kind == CMD_RESET:                       # payload: a fresh controller state
        if try_reset(safety[0], safety[1]):
            for j in range(int(mailbox[MB_LEN])):
                state[j] = mailbox[MB_DATA + j]
            status[FAULT_CODE] = 0
            status[CONSECUTIVE] = 0
            status[STATE] = RUNNING
            status[RESET_REFUSED] = 0
        else:
            status[RESET_REFUSED] = 1
    elif kind == CMD_GAINS:
        start = G_BOUNDS[index]
        for j in range(int(mailbox[MB_LEN])):
            gains[start + j] = mailbox[MB_DATA + j]
    elif kind == CMD_HOLD_OFF:
        safety[1][S_HOLDOFF] = mailbox[MB_DATA]
    elif kind == CMD_SWITCH:
        if index != int(gains[ACTIVE]):
            gains[PENDING] = gains[ACTIVE] + 1.0
            gains[ACTIVE] = index
    status[APPLIED_SAMPLE] = seq
    status[APPLIED] = int(mailbox[MB_SEQ])


@kernel_jit
def _record(hist, row, value_ns):
    b = value_ns // 1000
    if b < 0:
        b = 0
    elif b >= N_BINS:
        b = N_BINS - 1
    hist[row, b] += 1


def make_realtime_loop(control_cycle, safe_output, tag):
    """run_realtime around a cycle from maglevd.rt.cycle.make_cycle and the card's
    safe_output, both called as frozen globals (cacheable: maglevd.rt.entry);
    tag: as for make_cycle."""

    @closure_jit(tag)
    def run_realtime(dev, io, ctrl, safety, buf, ring, timing_col, status, mailbox, timing, params, ts):
        """Run until status[STOP_REQUEST] or params[P_MAX_CYCLES] cycles."""
        gains, cstate = ctrl
        sstate = safety[1]
        period = params[P_PERIOD_NS]
        spin = params[P_SPIN_NS]
        cap = ring.shape[0]
        status[STATE] = ARMED
        t0 = monotonic_ns(ts) + 2 * period          # first deadline: a little ahead
        status[T0_NS] = t0
        deadline = t0
        seq = status[CYCLES]
        t_last = 0.0
        status[STATE] = RUNNING
        while True:
            if status[STOP_REQUEST] != 0:
                break
            if params[P_MAX_CYCLES] > 0 and seq >= params[P_MAX_CYCLES]:
                break
            now = monotonic_ns(ts)
            if deadline - now > spin:
                sleep_until_ns(ts, deadline - spin)
            while True:
                now = monotonic_ns(ts)
                if now >= deadline:
                    break
            wake = now
            late = wake - deadline
            status[LAST_WAKE_NS] = wake
            if int(mailbox[MB_SEQ]) != status[APPLIED]:
                _apply_mailbox(mailbox, gains, cstate, safety, status, seq)
            row = ring[seq % cap]
            t_last = (wake - t0) * 1e-9
            fault = control_cycle(dev, io, ctrl, safety, buf, t_last, seq, row)
            if fault != 0 and status[STATE] != FAULT:
                status[FAULT_CODE] = fault
                status[STATE] = FAULT
            end = monotonic_ns(ts)
            exec_ns = end - wake
            row[timing_col] = late
            row[timing_col + 1] = exec_ns
            _record(timing, 0, late)
            _record(timing, 1, exec_ns)
            if late > status[LATE_MAX]:
                status[LATE_MAX] = late
            if exec_ns > status[EXEC_MAX]:
                status[EXEC_MAX] = exec_ns
            seq += 1
            status[CYCLES] = seq                      # publishes the row
            if params[P_NOTIFY_FD] >= 0 and (seq - 1) % params[P_NOTIFY_EVERY] == 0:    # row seq-1 is due
                notify(params[P_NOTIFY_FD], params[P_ONE:P_ONE + 1])
            deadline += period
            if end > deadline:                        # this cycle ran into the next one
                status[OVERRUNS] += 1
                status[CONSECUTIVE] += 1
                if params[P_POLICY] == POLICY_SKIP:
                    missed = (end - deadline) // period + 1
                    deadline += missed * period
                    status[SKIPPED] += missed
                if seq > params[P_GRACE] and status[CONSECUTIVE] >= params[P_FAULT_AFTER]:
                    latch(sstate, faults.OVERRUNS, -1, seq)     # the next cycle writes the safe state
            else:
                status[CONSECUTIVE] = 0
        status[STATE] = STOPPING
        safe_output(dev, t_last)
        status[STATE] = STOPPED

    return run_realtime
