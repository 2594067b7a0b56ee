"""The figures of one run -- per DOF the transient (settling, overshoot) and the
resolution at rest, per coil the control effort -- in one compiled pass over the
logged columns.  `maglevd report` and the campaign workers both use it (through
maglevd.tools.report.transient_and_effort); the definitions are metrics.py's
(settling_time, overshoot, rms), which tests/test_run_figures.py checks it against.

Why compiled: a campaign run of 0.5 s simulates in about 10 ms, and the same
figures from some hundred NumPy calls over strided columns took another 2.3 ms
(22 % of the run, all of it holding the worker's GIL).  Here each figure walks
one column at a time, its running values in scalars: 0.18 ms (per DOF) and
0.08 ms (per coil) for a 0.5 s run at 20 kHz, where row by row the coils took
0.11 ms (medians of 9, side by side).  Not on the cycle's path, so it may allocate (plain njit, not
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
def _filled(r, ref0):
    """A logged reference, or the configured one ref0 where none was logged (NaN)."""
    return ref0 if math.isnan(r) else r


@njit(cache=True, nogil=True)
def _ramps(a, b, step):
    """True when a -> b is one sample of a ramp at `step` per sample: a change,
    and no larger than the rate allows (a step is not a ramp; step <= 0: none)."""
    d = abs(b - a)
    return step > 0.0 and d > 0.0 and d <= step * (1.0 + 1e-9)


@njit(cache=True, nogil=True)
def _setpoint_back(r, nxt, value, step, last):
    """One sample of the setpoint, walking backwards: its own reference r, unless
    it ramps towards the next sample's nxt -- then the next sample's setpoint value."""
    return value if not last and _ramps(r, nxt, step) else r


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
    nxt = value = 0.0
    for j in range(n - 1, -1, -1):
        r = _filled(ref[j], ref0)
        value = _setpoint_back(r, nxt, value, step, j == n - 1)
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
def _first_target(ref, ref0, step, n):
    """The setpoint of sample 0 (setpoint_column's target[0]): the reference at
    the first sample that is not part of a ramp."""
    j = 0
    while j < n - 1 and _ramps(_filled(ref[j], ref0), _filled(ref[j + 1], ref0), step):
        j += 1
    return _filled(ref[j], ref0)


@njit(cache=True, nogil=True)
def dof_figures(t, pose, ref, ref0, steps, steady_start, steady_stop, out):
    """Per DOF k (columns of pose and ref, [n, 5]) into out[k, D_*]: the error from
    the setpoint (setpoint_column with ref0[k] and steps[k]), its settling into 2 %
    and 5 % of its initial value, its overshoot past zero, its rms about its mean
    and its mean over samples steady_start..steady_stop.  A DOF that starts within
    ten times its noise has no transient: NaN settling and overshoot.  Per DOF one
    pass backwards over its column (the setpoint of a ramp is where it ends; the
    last sample outside a band is the first found), then one over its samples at
    rest."""
    n = pose.shape[0]
    m = max(steady_stop - steady_start, 0)
    rest = np.empty(m)
    for k in range(5):              # DOF by DOF: each column a contiguous stream (the campaign's are column-major)
        e0 = pose[0, k] - _first_target(ref[:, k], ref0[k], steps[k], n) if n > 0 else math.nan
        band2, band5 = 0.02 * abs(e0), 0.05 * abs(e0)
        sign = 1.0 if e0 > 0.0 else (-1.0 if e0 < 0.0 else 0.0)
        value = nxt = past = 0.0
        last2 = last5 = -1
        for j in range(n - 1, -1, -1):
            r = _filled(ref[j, k], ref0[k])
            value = _setpoint_back(r, nxt, value, steps[k], j == n - 1)
            nxt = r
            e = pose[j, k] - value
            a = abs(e)
            if last2 < 0 and a > band2:
                last2 = j
            if last5 < 0 and a > band5:
                last5 = j
            past = max(past, -sign * e)
            if steady_start <= j < steady_stop:
                rest[j - steady_start] = e
        mean = 0.0
        for j in range(m):
            mean += rest[j]
        mean = mean / m if m > 0 else math.nan
        sq = 0.0
        for j in range(m):
            sq += (rest[j] - mean) ** 2
        resolution = math.sqrt(sq / m) if m > 0 else math.nan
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
    the time at the clamp (|volts| within one lsb of clamp_v) over the run.  Per
    coil one pass over its column, then one over its samples at rest for the
    deviations."""
    n = coil_currents.shape[0]
    m = steady_stop - steady_start
    at_clamp = clamp_v - lsb_v
    for c in range(5):              # coil by coil: each column a contiguous stream (the campaign's are column-major)
        peak_i = peak_v = rest_peak_v = sum_i = sum_v = sq_i = sq_v = clamp_count = 0.0
        for j in range(n):
            i = coil_currents[j, c]
            v = dac_codes[j, c] * lsb_v
            peak_i = max(peak_i, abs(i))
            peak_v = max(peak_v, abs(v))
            if abs(v) >= at_clamp:
                clamp_count += 1.0
            if steady_start <= j < steady_stop:
                sum_i += i
                sum_v += v
                sq_i += i * i
                sq_v += v * v
                rest_peak_v = max(rest_peak_v, abs(v))
        out[c, C_PEAK_I] = peak_i
        out[c, C_PEAK_V] = peak_v
        out[c, C_CLAMP_S] = clamp_count / rate_hz
        if m <= 0:                                  # no samples at rest
            for f in (C_REST_RMS_I, C_REST_RMS_V, C_REST_PEAK_V, C_REST_NOISE_V, C_REST_NOISE_I, C_REST_MEAN_SQ_I):
                out[c, f] = math.nan
            continue
        var_i = var_v = 0.0
        for j in range(steady_start, steady_stop):
            var_i += (coil_currents[j, c] - sum_i / m) ** 2
            var_v += (dac_codes[j, c] * lsb_v - sum_v / m) ** 2
        out[c, C_REST_RMS_I] = math.sqrt(sq_i / m)
        out[c, C_REST_RMS_V] = math.sqrt(sq_v / m)
        out[c, C_REST_PEAK_V] = rest_peak_v
        out[c, C_REST_NOISE_V] = math.sqrt(var_v / m)
        out[c, C_REST_NOISE_I] = math.sqrt(var_i / m)
        out[c, C_REST_MEAN_SQ_I] = sq_i / m
