"""The safety monitor: every check each sample, the first fault latched, and the
safe state imposed on the outputs until a reset that finds the cause gone.

    limits  float64[N_LIMITS]  from the `safety:` config (build_limits)
    state   float64[N_STATE]   counters, last readings, coil model, the latch
"""
import numpy as np

from hal.kernel_jit import inlined_kernel_jit, kernel_jit
from hal.stage_names import DOF_NAMES
from maglevd.rt.array_layout import ArrayLayout
from maglevd.safety import checks, faults

SAFE_CODE = 0           # the DAC code of 0 V: every amplifier input off

LIMITS = ArrayLayout([
    ("enabled", 1), ("v_min", 1), ("v_max", 1), ("range_n", 1), ("stuck_n", 1), ("jump", 1), ("jump_n", 1),
    ("travel_n", 1),
    ("travel", 5),              # pose limits (m, rad)
    ("coil_r", 5),              # the coil model (ohm, H) the residual check runs
    ("coil_l", 5),
    ("k_a", 1), ("clamp", 1), ("dt", 1), ("coil_a", 1), ("coil_frac", 1), ("coil_s", 1),
    ("card_timeout", 1),        # s, the card's own output watchdog (hal.card.Card.output_timeout_s; 0: none)
    ("rearm", 1),               # samples of lift-off hold-off after a reset
    ("stop_lateral", 1),        # m, the lateral clearance to the stops: a lateral sensor there is at its rail
    ("park", 1), ("park_speed", 1), ("park_settle_n", 1), ("park_max_s", 1),     # maglevd.safety.park
])
(L_ENABLED, L_V_MIN, L_V_MAX, L_RANGE_N, L_STUCK_N, L_JUMP, L_JUMP_N, L_TRAVEL_N, L_TRAVEL, L_COIL_R, L_COIL_L,
 L_K_A, L_CLAMP, L_DT, L_COIL_A, L_COIL_FRAC, L_COIL_S, L_CARD_TIMEOUT, L_REARM, L_STOP_LATERAL, L_PARK, L_PARK_SPEED,
 L_PARK_SETTLE_N, L_PARK_MAX_S) = LIMITS.offsets(*LIMITS.names())
LATERAL_SENSORS = (0, 2)        # h1, h3 (paper 001 eq. 13); h2, h4, h5 are vertical
RAIL_TOLERANCE = 0.1e-3         # m: within this of the stop clearance a lateral sensor is "at the stop"
N_LIMITS = LIMITS.size

STATE = ArrayLayout([
    ("latch", 1), ("channel", 1), ("sample", 1), ("started", 1),
    ("range", 5),               # debounce counters per gap sensor
    ("stuck", 5),
    ("last_code", 5),           # the previous sample's ADC codes
    ("jump", 5),
    ("last_gap", 5),            # the previous sample's gaps (m)
    ("travel", 5),              # debounce counters per DOF
    ("coil", 5),                # debounce counters per coil
    ("model", 5),               # model currents of the RL check (A)
    ("model_decay", 6),         # the dt (s) its decays were computed for, then exp(-R dt / L) per coil
    ("t_prev", 1),              # time of the previous sample (s)
    ("volts_prev", 5),          # amplifier inputs written at the previous sample (V)
    ("holdoff", 1),             # samples left in which range, stuck and travel are not checked (lift-off, park)
    ("park_t0", 1),             # s, when parking after a fault began; -1: not parking (maglevd.safety.park)
    ("park_landed", 1),         # samples the pose has been on the stop
    ("parked", 1),              # 1 once parked: the outputs are safe
])
(S_LATCH, S_CHANNEL, S_SAMPLE, S_STARTED, S_RANGE, S_STUCK, S_LAST_CODE, S_JUMP, S_LAST_GAP, S_TRAVEL, S_COIL,
 S_MODEL, S_MODEL_DECAY, S_T_PREV, S_VOLTS_PREV, S_HOLDOFF, S_PARK_T0, S_PARK_LANDED, S_PARKED) = STATE.offsets(*STATE.names())
N_STATE = STATE.size


def build_limits(config, card_timeout_s):
    """The limits from the `safety:` config; card_timeout_s: after this long without
    a write the card drives its outputs to 0 V by itself (0: it holds them)."""
    sf = config["safety"]
    cl = config["controller"]["current_loop"]
    rate = config["loop"]["rate_hz"]
    lim = np.zeros(N_LIMITS)
    lim[L_ENABLED] = 1.0 if sf["enabled"] else 0.0
    lim[L_V_MIN], lim[L_V_MAX] = sf["gap_v_min"], sf["gap_v_max"]
    lim[L_RANGE_N] = sf["range_samples"]
    lim[L_STUCK_N] = max(1, round(sf["stuck_ms"] * 1e-3 * rate))
    lim[L_JUMP], lim[L_JUMP_N] = sf["jump_m"], sf["jump_samples"]
    lim[L_TRAVEL:L_TRAVEL + 5] = [sf["travel"][k] for k in DOF_NAMES]
    lim[L_TRAVEL_N] = sf["travel_samples"]
    lim[L_COIL_R:L_COIL_R + 5] = cl["coil_resistance"]
    lim[L_COIL_L:L_COIL_L + 5] = cl["coil_inductance"]
    lim[L_K_A], lim[L_CLAMP], lim[L_DT] = cl["amplifier_gain"], cl["clamp_v"], 1.0 / rate
    lim[L_COIL_A], lim[L_COIL_FRAC] = sf["coil_threshold_a"], sf["coil_fraction"]
    lim[L_COIL_S] = sf["coil_ms"] * 1e-3           # s: the coil check counts time, not samples (checks.py)
    lim[L_CARD_TIMEOUT] = card_timeout_s
    lim[L_REARM] = round(sf["rearm_s"] * rate)
    lim[L_STOP_LATERAL] = sf["stop_lateral_m"]
    lim[L_PARK] = 1.0 if sf["park_after_fault"] else 0.0
    lim[L_PARK_SPEED], lim[L_PARK_MAX_S] = sf["park_speed"], sf["park_max_s"]
    lim[L_PARK_SETTLE_N] = max(1, round(0.05 * rate))              # 50 ms on the stop
    return lim


def new_state():
    s = np.zeros(N_STATE)
    s[S_CHANNEL] = -1.0
    s[S_PARK_T0] = -1.0
    s[S_MODEL_DECAY] = np.nan          # no dt yet: the first sample computes the decays
    return s


@kernel_jit
def latch(state, code, channel, seq):
    if state[S_LATCH] == 0.0:
        state[S_LATCH] = code
        state[S_CHANNEL] = channel
        state[S_SAMPLE] = seq


@inlined_kernel_jit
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
    if holdoff:                                 # lifting off the stops after a reset: range, stuck, travel wait
        state[S_HOLDOFF] -= 1.0
    ch = checks.sensor_range(adc, adc_lsb, lim[L_V_MIN], lim[L_V_MAX], lim[L_RANGE_N], state, S_RANGE)
    if ch >= 0 and not holdoff:
        latch(state, faults.SENSOR_RANGE, ch, seq)
    ch = checks.sensor_stuck(adc, lim[L_STUCK_N], state, S_STUCK, S_LAST_CODE)
    if ch >= 0 and not holdoff:                 # a sensor at its rail on the stop reads a constant code
        latch(state, faults.SENSOR_STUCK, ch, seq)
    # the carrier may move further when more time passed (a late cycle, a stall)
    steps = dt / lim[L_DT] if dt > lim[L_DT] else 1.0
    ch = checks.sensor_jump(si, lim[L_JUMP] * steps, lim[L_JUMP_N], state, S_JUMP, S_LAST_GAP)
    if ch >= 0:
        latch(state, faults.SENSOR_JUMP, ch, seq)
    ch = checks.coil_mismatch(si[5:10], state[S_VOLTS_PREV:S_VOLTS_PREV + 5], lim[L_COIL_R:L_COIL_R + 5],
                              lim[L_COIL_L:L_COIL_L + 5], lim[L_K_A], lim[L_CLAMP], dt, lim[L_CARD_TIMEOUT],
                              lim[L_COIL_A], lim[L_COIL_FRAC], lim[L_COIL_S], state, S_COIL, S_MODEL, S_MODEL_DECAY)
    for k in range(5):                          # the output this sample writes, for the next one's model
        state[S_VOLTS_PREV + k] = volts[k]
    if ch >= 0:
        latch(state, faults.COIL_MISMATCH, ch, seq)
    ch = checks.travel(pose, lim[L_TRAVEL:L_TRAVEL + 5], lim[L_TRAVEL_N], state, S_TRAVEL)
    if ch >= 0 and not holdoff:
        latch(state, faults.TRAVEL, ch, seq)
    return int(state[S_LATCH])


@kernel_jit
def outputs_safe(state):
    """The outputs were the safe state this sample: the coil model must see the 0 V
    that was applied, not the controller's command, or a coil fault could never
    be reset while the controller keeps commanding."""
    for k in range(5):
        state[S_VOLTS_PREV + k] = 0.0


@kernel_jit
def _active(state, start, channel):
    if channel >= 0:
        return state[start + channel] > 0.0
    for k in range(5):
        if state[start + k] > 0.0:
            return True
    return False


@kernel_jit
def _vertical_sensors_live(lim, state):
    """The vertical gap sensors are in range and not stuck: the carrier is seen.
    Not stuck: the code has not stayed the same for half the stuck check's time
    (one repeated code is normal: a live sensor's noise spans a few codes, and
    two samples in a row share one about a quarter of the time)."""
    for j in range(5):
        if j != LATERAL_SENSORS[0] and j != LATERAL_SENSORS[1]:
            if state[S_RANGE + j] > 0.0 or state[S_STUCK + j] >= 0.5 * lim[L_STUCK_N]:
                return False
    return True


@kernel_jit
def explained_by_a_stop(lim, state, ch):
    """A lateral sensor at its rail while the vertical sensors are live: in the safe
    state the carrier rests on a lateral stop (X and theta are unstable at 0 V,
    paper 000 §II), where a lateral sensor reads its rail; the geometry explains it,
    so it is not a dead sensor.  (A sensor that really died at its rail is caught
    again once the lift-off hold-off after the reset ends.)"""
    if ch != LATERAL_SENSORS[0] and ch != LATERAL_SENSORS[1]:
        return False
    return abs(state[S_LAST_GAP + ch]) >= lim[L_STOP_LATERAL] - RAIL_TOLERANCE and _vertical_sensors_live(lim, state)


@kernel_jit
def cause_present(lim, state):
    """True while the condition that latched the fault still holds (a reset must
    wait).  A carrier resting on its stops after the safe state is not a cause:
    a lateral sensor at its rail there is explained by the stop, and range,
    stuck and travel are held off while it lifts off (safety.rearm_s)."""
    code, ch = int(state[S_LATCH]), int(state[S_CHANNEL])
    if code in (faults.SENSOR_RANGE, faults.SENSOR_STUCK, faults.SENSOR_JUMP) and explained_by_a_stop(lim, state, ch):
        return False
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


@kernel_jit
def try_reset(lim, state):
    """Clear the latch if its cause is gone, and hold range, stuck and travel off for
    the lift-off (lim[L_REARM] samples); returns True when cleared."""
    if cause_present(lim, state):
        return False
    state[S_LATCH] = 0.0
    state[S_CHANNEL] = -1.0
    state[S_HOLDOFF] = lim[L_REARM]
    state[S_PARK_T0] = -1.0                      # a parked carrier lifts off its stop from here
    state[S_PARK_LANDED] = 0.0
    state[S_PARKED] = 0.0
    for k in range(5):                          # every debounce counter but jump's
        state[S_RANGE + k] = 0.0
        state[S_STUCK + k] = 0.0
        state[S_TRAVEL + k] = 0.0
        state[S_COIL + k] = 0.0
    return True
