"""Closed-loop figures of merit, as paper 000 Table II and paper 001 report them.

All functions take plain arrays: t (s) and an error signal e = y - r per DOF.
"""
import numpy as np


def settling_time(t, e, fraction):
    """Time after which |e| stays within fraction * |e(0)|, from t[0]; NaN if it never
    settles within the record (or the band is below the noise at the end)."""
    band = fraction * abs(e[0])
    outside = np.nonzero(np.abs(e) > band)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last >= len(e) - 1:
        return float("nan")
    return float(t[last + 1] - t[0])


def overshoot(e):
    """Largest excursion past zero against the initial error's sign: (absolute, % of |e(0)|)."""
    e0 = e[0]
    if e0 == 0:
        return 0.0, 0.0
    past = np.max(-np.sign(e0) * e)
    past = max(float(past), 0.0)
    return past, 100.0 * past / abs(e0)


def rms(x):
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def frequency_response(r, y, rate_hz, segment=None):
    """Closed-loop response H = Pyr / Prr and coherence by Welch averaging (Hann
    window, 50 % overlap).  Returns (f, |H|, phase (deg), coherence)."""
    n = len(r)
    if segment is None:     # about a quarter of the record: 6-7 averages, fine low-frequency bins
        segment = int(min(n, max(256, 2 ** int(np.log2(n / 4)))))
    w = np.hanning(segment)
    step = segment // 2
    prr = pyy = pyr = 0.0
    count = 0
    for start in range(0, n - segment + 1, step):
        rr = np.fft.rfft(w * (r[start:start + segment] - np.mean(r[start:start + segment])))
        yy = np.fft.rfft(w * (y[start:start + segment] - np.mean(y[start:start + segment])))
        prr = prr + np.abs(rr) ** 2
        pyy = pyy + np.abs(yy) ** 2
        pyr = pyr + yy * np.conj(rr)
        count += 1
    f = np.fft.rfftfreq(segment, 1.0 / rate_hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pyr / prr
        coh = np.abs(pyr) ** 2 / (prr * pyy)
    return f, np.abs(h), np.degrees(np.angle(h)), coh


def bandwidth_3db(f, mag, coh, f_lo, f_hi, min_coherence=0.8):
    """Lowest frequency in [f_lo, f_hi] where |H| falls below 1/sqrt(2) for good, among
    bins with coherence >= min_coherence; NaN when it does not fall in the band."""
    ok = (f >= f_lo) & (f <= f_hi) & (coh >= min_coherence)
    fs, ms = f[ok], mag[ok]
    if len(fs) < 3:
        return float("nan")
    below = ms < 10 ** (-3 / 20)
    for k in range(len(fs)):
        if below[k] and np.all(below[k:k + 3]):
            if k == 0:
                return float(fs[0])
            # interpolate in dB between the last bin above and this one
            m0, m1 = 20 * np.log10(ms[k - 1]), 20 * np.log10(ms[k])
            return float(fs[k - 1] + (fs[k] - fs[k - 1]) * (-3 - m0) / (m1 - m0))
    return float("nan")
