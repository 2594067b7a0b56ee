"""One check per function: a debounced condition over the readings of this
sample.  Each takes its counters in `state` at `off` and returns the channel
that tripped, or -1.  Thresholds come from `limits` (maglevd.safety.monitor)."""
import math

from hal.kernel_jit import kernel_jit


@kernel_jit
def debounce(state, idx, condition, samples):
    """Count consecutive samples with condition; True once `samples` are reached."""
    if condition:
        state[idx] += 1.0
    else:
        state[idx] = 0.0
    return state[idx] >= samples


@kernel_jit
def debounce_time(state, idx, condition, dt, hold_s):
    """Seconds the condition has been seen to hold: from the first sample it holds,
    each later one adds its dt; True once hold_s is reached (the counter is above 0
    while it holds).  The first sample adds nothing, since one reading after a
    stall shows the condition now, not that it held through the stall."""
    if condition:
        state[idx] = state[idx] + dt if state[idx] > 0.0 else 1e-12
    else:
        state[idx] = 0.0
    return state[idx] >= hold_s


@kernel_jit
def sensor_range(codes, lsb, v_min, v_max, samples, state, off):
    """A gap sensor (ADC channels 0..4) outside [v_min, v_max] V: out of range, or
    no signal (0 V)."""
    tripped = -1
    for j in range(5):
        v = codes[j] * lsb
        if debounce(state, off + j, v < v_min or v > v_max, samples) and tripped < 0:
            tripped = j
    return tripped


@kernel_jit
def sensor_stuck(codes, samples, state, off, last):
    """A gap sensor whose ADC code has not changed for `samples` samples."""
    tripped = -1
    for j in range(5):
        same = codes[j] == state[last + j]
        state[last + j] = codes[j]
        if debounce(state, off + j, same, samples) and tripped < 0:
            tripped = j
    return tripped


@kernel_jit
def sensor_jump(gaps, max_step, samples, state, off, last):
    """A gap sensor that moves more than max_step (m) since the previous sample,
    `samples` times running (the caller scales max_step by the time that passed)."""
    tripped = -1
    for j in range(5):
        step = abs(gaps[j] - state[last + j])
        state[last + j] = gaps[j]
        if debounce(state, off + j, step > max_step, samples) and tripped < 0:
            tripped = j
    return tripped


@kernel_jit
def non_finite(values):
    for j in range(values.shape[0]):
        if not math.isfinite(values[j]):
            return j
    return -1


@kernel_jit
def travel(pose, limits, samples, state, off):
    """The pose beyond +-limits on any DOF."""
    tripped = -1
    for d in range(5):
        if debounce(state, off + d, abs(pose[d]) > limits[d], samples) and tripped < 0:
            tripped = d
    return tripped


@kernel_jit
def coil_mismatch(i_meas, volts, r, ind, k_a, clamp, dt, card_timeout, threshold, fraction, hold_s, state, off, model,
                  decay):
    """Each coil's measured current against an RL model (paper 001 eq. 8-9) driven
    by the commanded amplifier input: an open coil or a stuck amplifier shows as
    a residual beyond threshold + fraction * max(|model|, |measured|) for hold_s
    seconds (the larger of the two: a healthy coil off the model's R and L lags
    it through the model's zero crossings, where |model| alone is near 0).
    dt is the real time since the previous sample (a late cycle held the output
    longer, and the model must see that too); when dt exceeds card_timeout (> 0:
    the card's own watchdog) the card drove 0 V after card_timeout, and so does the
    model: a host stall is the overrun check's to judge, not a coil fault.
    The residual must persist for a time, not a number of samples: after a stall
    the catch-up cycles come microseconds apart, and counted as samples a
    transient lasting a few of them had tripped the check in 40 us of real time.
    state[decay] is the dt the decays state[decay + 1 + k] = exp(-R dt / L) were
    computed for: the same dt (every sample in lockstep) reuses them."""
    tripped = -1
    if state[decay] != dt:
        for k in range(5):
            state[decay + 1 + k] = math.exp(-r[k] / ind[k] * dt)     # exact for a held input
        state[decay] = dt
    watchdog_fired = card_timeout > 0.0 and dt > card_timeout
    for k in range(5):
        u = min(max(volts[k], -clamp), clamp)
        a = math.exp(-r[k] / ind[k] * card_timeout) if watchdog_fired else state[decay + 1 + k]
        state[model + k] = a * state[model + k] + (1.0 - a) * k_a * u / r[k]
        if watchdog_fired:                       # held for card_timeout, then 0 V for the rest of dt
            state[model + k] *= math.exp(-r[k] / ind[k] * (dt - card_timeout))
        residual = abs(i_meas[k] - state[model + k])
        bad = residual > threshold + fraction * max(abs(state[model + k]), abs(i_meas[k]))
        if debounce_time(state, off + k, bad, dt, hold_s) and tripped < 0:
            tripped = k
    return tripped
