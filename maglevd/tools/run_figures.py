"""The figures of one run -- per DOF the transient (settling, overshoot) and the
resolution at rest, per coil the control effort -- in one compiled pass over the
logged columns.  `maglevd report` and the campaign workers both use it (through
maglevd.tools.report.transient_and_effort); the definitions are metrics.py's
(settling_time, overshoot, rms), which tests/test_run_figures.py checks it against.

Why compiled: a campaign run of 0.5 s simulates in about 10 ms, and the same
figures from some hundred NumPy calls over strided columns took another 2.3 ms
(22 % of the run, all of it holding the worker's GIL).  One pass here takes a
tenth of that.  Not on the cycle's path, so it may allocate (plain njit, not
hal.kernel_jit's no-refcount options).
"""
import math

import numpy as np
from numba import njit

# columns of the per-DOF figures
D_INITIAL, D_SETTLE_2, D_SETTLE_5, D_OVERSHOOT, D_OVERSHOOT_PCT, D_RESOLUTION, D_STEADY_MEAN = range(7)
N_DOF_FIGURES = 7
# columns of the per-coil figures
(C_PEAK_I, C_PEAK_V, C_REST_RMS_I, C_REST_RMS_V, C_REST_PEAK_V, C_REST_NOISE_V, C_REST_NOISE_I,
 C_CLAMP_S, C_REST_MEAN_SQ_I) = range(9)
N_COIL_FIGURES = 9


@njit(cache=True, nogil=True)
def setpoint_column(ref, ref0, step, target):
    """What a DOF's transient is measured against: the reference itself, except
    where it slews at controller.reference_rate (the soft start, a rate-limited
    change; maglevd.controllers.reference).  Each sample of a ramp -- a change of
    at most `step` per sample -- takes the value the ramp ends at, so settling
    and overshoot are counted from the start of the move, as paper 000's Table II
    counts them from the release.  step <= 0: the reference throughout.  A NaN
    (no controller state logged there) is the configured reference ref0."""
    n = len(ref)
    if n == 0:
        return
    if step <= 0.0 or n < 2:
        for j in range(n):
            target[j] = ref0 if math.isnan(ref[j]) else ref[j]
        return
    limit = step * (1.0 + 1e-9)
    nxt = ref0 if math.isnan(ref[n - 1]) else ref[n - 1]
    value = nxt
    target[n - 1] = value
    for j in range(n - 2, -1, -1):
        r = ref0 if math.isnan(ref[j]) else ref[j]
        d = abs(nxt - r)
        if not (d > 0.0 and d <= limit):          # not a ramp sample: its own value
            value = r
        target[j] = value
        nxt = r


@njit(cache=True, nogil=True)
def _settling(t, last_outside, n):
    """metrics.settling_time from the last sample outside the band (-1: none)."""
    if last_outside < 0:
        return 0.0
    if last_outside >= n - 1:
        return math.nan
    return t[last_outside + 1] - t[0]


@njit(cache=True, nogil=True)
def dof_figures(t, pose, ref, ref0, steps, steady_start, steady_stop, out):
    """Per DOF k (columns of pose and ref, [n, 5]) into out[k, D_*]: the error from
    the setpoint (setpoint_column with ref0[k] and steps[k]), its settling into 2 % and 5 % of
    its initial value, its overshoot past zero, its rms about its mean and its
    mean over samples steady_start..steady_stop.  A DOF that starts within ten
    times its noise has no transient: NaN settling and overshoot."""
    n = pose.shape[0]
    target = np.empty(n)
    e = np.empty(n)
    m = steady_stop - steady_start
    for k in range(5):
        setpoint_column(ref[:, k], ref0[k], steps[k], target)
        for j in range(n):
            e[j] = pose[j, k] - target[j]
        mean = 0.0
        for j in range(steady_start, steady_stop):
            mean += e[j]
        mean = mean / m if m > 0 else math.nan
        sq = 0.0
        for j in range(steady_start, steady_stop):
            sq += (e[j] - mean) ** 2
        resolution = math.sqrt(sq / m) if m > 0 else math.nan
        e0 = e[0]
        past = 0.0
        last2 = last5 = -1
        band2, band5 = 0.02 * abs(e0), 0.05 * abs(e0)
        sign = 1.0 if e0 > 0.0 else (-1.0 if e0 < 0.0 else 0.0)
        for j in range(n):
            a = abs(e[j])
            if a > band2:
                last2 = j
            if a > band5:
                last5 = j
            past = max(past, -sign * e[j])
        out[k, D_INITIAL] = e0
        out[k, D_RESOLUTION] = resolution
        out[k, D_STEADY_MEAN] = mean
        if abs(e0) > 10.0 * resolution:
            out[k, D_SETTLE_2] = _settling(t, last2, n)
            out[k, D_SETTLE_5] = _settling(t, last5, n)
            out[k, D_OVERSHOOT] = past if e0 != 0.0 else 0.0
            out[k, D_OVERSHOOT_PCT] = 100.0 * past / abs(e0) if e0 != 0.0 else 0.0
        else:
            for c in (D_SETTLE_2, D_SETTLE_5, D_OVERSHOOT, D_OVERSHOOT_PCT):
                out[k, c] = math.nan


@njit(cache=True, nogil=True)
def coil_figures(coil_currents, dac_codes, lsb_v, clamp_v, rate_hz, steady_start, steady_stop, out):
    """Per coil c into out[c, C_*]: peak |current| and |volts| (DAC codes x lsb_v)
    over the run; at rest (samples steady_start..steady_stop) the rms current and
    volts, the peak |volts|, the standard deviations (the noise about the mean: a
    payload's static current is load, not noise) and the mean square current;
    the time at the clamp (|volts| within one lsb of clamp_v) over the run."""
    n = coil_currents.shape[0]
    m = steady_stop - steady_start
    at_clamp = clamp_v - lsb_v
    for c in range(5):
        peak_i = peak_v = 0.0
        clamp_count = 0
        for j in range(n):
            peak_i = max(peak_i, abs(coil_currents[j, c]))
            v = abs(dac_codes[j, c] * lsb_v)
            peak_v = max(peak_v, v)
            if v >= at_clamp:
                clamp_count += 1
        out[c, C_PEAK_I] = peak_i
        out[c, C_PEAK_V] = peak_v
        out[c, C_CLAMP_S] = clamp_count / rate_hz
        if m <= 0:                                  # no samples at rest
            for f in (C_REST_RMS_I, C_REST_RMS_V, C_REST_PEAK_V, C_REST_NOISE_V, C_REST_NOISE_I, C_REST_MEAN_SQ_I):
                out[c, f] = math.nan
            continue
        sum_i = sum_v = sq_i = sq_v = rest_peak_v = 0.0
        for j in range(steady_start, steady_stop):
            i = coil_currents[j, c]
            v = dac_codes[j, c] * lsb_v
            sum_i += i
            sum_v += v
            sq_i += i * i
            sq_v += v * v
            rest_peak_v = max(rest_peak_v, abs(v))
        mean_i, mean_v = sum_i / m, sum_v / m
        var_i = var_v = 0.0
        for j in range(steady_start, steady_stop):
            var_i += (coil_currents[j, c] - mean_i) ** 2
            var_v += (dac_codes[j, c] * lsb_v - mean_v) ** 2
        out[c, C_REST_RMS_I] = math.sqrt(sq_i / m)
        out[c, C_REST_RMS_V] = math.sqrt(sq_v / m)
        out[c, C_REST_PEAK_V] = rest_peak_v
        out[c, C_REST_NOISE_V] = math.sqrt(var_v / m)
        out[c, C_REST_NOISE_I] = math.sqrt(var_i / m)
        out[c, C_REST_MEAN_SQ_I] = sq_i / m
