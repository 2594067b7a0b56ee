"""The safety monitor: every check each sample, the first fault latched, and the
safe state imposed on the outputs until a reset that finds the cause gone.

    limits  float64[N_LIMITS]  from the `safety:` config (build_limits)
    state   float64[N_STATE]   counters, last readings, coil model, the latch
"""
import numpy as np
from numba import njit

from maglevd.safety import checks, faults

SAFE_CODE = 0           # the DAC code of 0 V: every amplifier input off

# limits
L_ENABLED, L_V_MIN, L_V_MAX, L_RANGE_N, L_STUCK_N, L_JUMP, L_JUMP_N, L_TRAVEL_N = range(8)
L_TRAVEL = 8            # 5
L_COIL_R = 13           # 5
L_COIL_L = 18           # 5
L_K_A, L_CLAMP, L_DT, L_COIL_A, L_COIL_FRAC, L_COIL_N, L_REARM = range(23, 30)
N_LIMITS = 30
# state
S_LATCH, S_CHANNEL, S_SAMPLE, S_STARTED = range(4)
S_RANGE = 4             # 5 counters
S_STUCK = 9             # 5 counters
S_LAST_CODE = 14        # 5
S_JUMP = 19             # 5 counters
S_LAST_GAP = 24         # 5
S_TRAVEL = 29           # 5 counters
S_COIL = 34             # 5 counters
S_MODEL = 39            # 5 model currents
S_T_PREV = 44           # time of the previous sample (s)
S_VOLTS_PREV = 45       # 5 amplifier inputs written at the previous sample (V)
S_HOLDOFF = 50          # samples left in which range and travel are not checked (lift-off after a reset)
N_STATE = 51


def build_limits(config):
    sf = config["safety"]
    cl = config["controller"]["current_loop"]
    rate = config["loop"]["rate_hz"]
    lim = np.zeros(N_LIMITS)
    lim[L_ENABLED] = 1.0 if sf["enabled"] else 0.0
    lim[L_V_MIN], lim[L_V_MAX] = sf["gap_v_min"], sf["gap_v_max"]
    lim[L_RANGE_N] = sf["range_samples"]
    lim[L_STUCK_N] = max(1, round(sf["stuck_ms"] * 1e-3 * rate))
    lim[L_JUMP], lim[L_JUMP_N] = sf["jump_m"], sf["jump_samples"]
    lim[L_TRAVEL:L_TRAVEL + 5] = [sf["travel"][k] for k in ("X", "theta", "Z", "phi", "psi")]
    lim[L_TRAVEL_N] = sf["travel_samples"]
    lim[L_COIL_R:L_COIL_R + 5] = cl["coil_resistance"]
    lim[L_COIL_L:L_COIL_L + 5] = cl["coil_inductance"]
    lim[L_K_A], lim[L_CLAMP], lim[L_DT] = cl["amplifier_gain"], cl["clamp_v"], 1.0 / rate
    lim[L_COIL_A], lim[L_COIL_FRAC] = sf["coil_threshold_a"], sf["coil_fraction"]
    lim[L_COIL_N] = max(1, round(sf["coil_ms"] * 1e-3 * rate))
    lim[L_REARM] = round(sf["rearm_s"] * rate)
    return lim


def new_state():
    s = np.zeros(N_STATE)
    s[S_CHANNEL] = -1.0
    return s


@njit(cache=True, nogil=True)
def latch(state, code, channel, seq):
    if state[S_LATCH] == 0.0:
        state[S_LATCH] = code
        state[S_CHANNEL] = channel
        state[S_SAMPLE] = seq


@njit(cache=True, nogil=True)
def safety_step(adc, adc_lsb, si, pose, volts, lim, state, seq, t):
    """Run every check on this sample (adc: codes, adc_lsb: volts per code, t: its
    time); returns the latched fault code (0: none)."""
    if lim[L_ENABLED] == 0.0:
        return 0
    if state[S_STARTED] == 0.0:                 # first sample: prime the last-reading memories
        for j in range(5):
            state[S_LAST_CODE + j] = adc[j] + 1
            state[S_LAST_GAP + j] = si[j]
            state[S_MODEL + j] = si[5 + j]
        state[S_T_PREV] = t - lim[L_DT]
        state[S_STARTED] = 1.0
    dt = t - state[S_T_PREV]
    state[S_T_PREV] = t
    ch = checks.non_finite(si)
    if ch < 0:
        ch = checks.non_finite(pose)
    if ch >= 0:
        latch(state, faults.NON_FINITE, ch, seq)
    holdoff = state[S_HOLDOFF] > 0.0
    if holdoff:                                 # lifting off the stops after a reset
        state[S_HOLDOFF] -= 1.0
    ch = checks.sensor_range(adc, adc_lsb, lim[L_V_MIN], lim[L_V_MAX], lim[L_RANGE_N], state, S_RANGE)
    if ch >= 0 and not holdoff:
        latch(state, faults.SENSOR_RANGE, ch, seq)
    ch = checks.sensor_stuck(adc, lim[L_STUCK_N], state, S_STUCK, S_LAST_CODE)
    if ch >= 0:
        latch(state, faults.SENSOR_STUCK, ch, seq)
    # the carrier may move further when more time passed (a late cycle, a stall)
    steps = dt / lim[L_DT] if dt > lim[L_DT] else 1.0
    ch = checks.sensor_jump(si, lim[L_JUMP] * steps, lim[L_JUMP_N], state, S_JUMP, S_LAST_GAP)
    if ch >= 0:
        latch(state, faults.SENSOR_JUMP, ch, seq)
    ch = checks.coil_mismatch(si[5:10], state[S_VOLTS_PREV:S_VOLTS_PREV + 5], lim[L_COIL_R:L_COIL_R + 5],
                              lim[L_COIL_L:L_COIL_L + 5], lim[L_K_A], lim[L_CLAMP], dt, lim[L_COIL_A],
                              lim[L_COIL_FRAC], lim[L_COIL_N], state, S_COIL, S_MODEL)
    for k in range(5):                          # the output this sample writes, for the next one's model
        state[S_VOLTS_PREV + k] = volts[k]
    if ch >= 0:
        latch(state, faults.COIL_MISMATCH, ch, seq)
    ch = checks.travel(pose, lim[L_TRAVEL:L_TRAVEL + 5], lim[L_TRAVEL_N], state, S_TRAVEL)
    if ch >= 0 and not holdoff:
        latch(state, faults.TRAVEL, ch, seq)
    return int(state[S_LATCH])


@njit(cache=True, nogil=True)
def _active(state, start, channel):
    if channel >= 0:
        return state[start + channel] > 0.0
    for k in range(5):
        if state[start + k] > 0.0:
            return True
    return False


@njit(cache=True, nogil=True)
def cause_present(state):
    """True while the condition that latched the fault still holds (a reset must
    wait).  A carrier resting on its stops after the safe state is not a cause:
    range and travel are held off while it lifts off (safety.rearm_s)."""
    code, ch = int(state[S_LATCH]), int(state[S_CHANNEL])
    if code == faults.SENSOR_RANGE:
        return _active(state, S_RANGE, ch)
    if code == faults.SENSOR_STUCK:
        return _active(state, S_STUCK, ch)
    if code == faults.SENSOR_JUMP:
        return _active(state, S_JUMP, ch) or _active(state, S_STUCK, ch) or \
            state[S_LAST_GAP + max(ch, 0)] <= -0.99e-3          # a dead sensor reads 0 V = -1 mm
    if code == faults.COIL_MISMATCH:
        return _active(state, S_COIL, ch)
    return False              # overruns, travel, non-finite: cleared by the operator


@njit(cache=True, nogil=True)
def try_reset(state, holdoff_samples):
    """Clear the latch if its cause is gone; returns True when cleared."""
    if cause_present(state):
        return False
    state[S_LATCH] = 0.0
    state[S_CHANNEL] = -1.0
    state[S_HOLDOFF] = holdoff_samples
    for i in range(S_RANGE, S_LAST_CODE):
        state[i] = 0.0
    for i in range(S_TRAVEL, S_MODEL):
        state[i] = 0.0
    return True
