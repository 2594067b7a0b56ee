"""One PNG overview of a maglevd log, readable at a glance.

A column of panels sharing the time axis:
    X, theta, Z, phi, psi   measured pose (µm, µrad), the true pose dashed when the
                            log has /sim/truth, the reference dotted when it moves;
                            a text box with the report's settling (2 %), overshoot
                            and resolution for that DOF (maglevd.tools.report.analyse)
    coil currents           measured, and commanded (dashed) when the controller logs i_cmd
    DAC volts               the 5 coils' output, with the amplifier clamp ±clamp_v
    loop timing             lateness / execution time (µs) from /maglev/timing;
                            lockstep (sim) runs have none, and the panel says so

Drawn with matplotlib's Agg canvas directly (no pyplot, no GUI, no global figure
state).  Long logs are decimated to a min/max envelope of about 5000 points a line,
so peaks survive and drawing stays fast whatever the log's length.  The PNG is
written to a temporary file beside the output and renamed into place, so a failed
plot never leaves a partial PNG.
"""
import os

import numpy as np

from hal.channels import ChannelMap
from hal.stage_names import COIL_NAMES, DOF_NAMES
from maglevd.log.reader import Log, LogError
from maglevd.tools.export import atomic_output, timing_columns
from maglevd.tools.output_path import check_output_path
from maglevd.tools.report import analyse

MAX_POINTS = 5000                   # per drawn line
ANGLES = ("theta", "phi", "psi")
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def envelope(t, y, max_points=MAX_POINTS):
    """(t, y) decimated to at most ~max_points: each bucket of samples contributes its
    minimum and its maximum, in time order, so spikes and the noise band stay visible.
    y may be 1-D or [N, k] (each column its own min/max; t then has one row per point)."""
    n = len(t)
    if n <= max_points:
        return t, y
    per = int(np.ceil(n / (max_points // 2)))
    nb = n // per
    y2 = y.reshape(n, -1)
    body = y2[:nb * per].reshape(nb, per, -1)
    base = (np.arange(nb) * per)[:, None]
    i_min = base + np.nanargmin(np.where(np.isnan(body), np.inf, body), axis=1)
    i_max = base + np.nanargmax(np.where(np.isnan(body), -np.inf, body), axis=1)
    idx = np.stack([np.minimum(i_min, i_max), np.maximum(i_min, i_max)], axis=1).reshape(2 * nb, -1)
    if nb * per < n:                # the last, partial bucket
        tail = y2[nb * per:]
        lo = nb * per + np.argmin(tail, axis=0)
        hi = nb * per + np.argmax(tail, axis=0)
        idx = np.vstack([idx, np.minimum(lo, hi), np.maximum(lo, hi)])
    cols = np.arange(y2.shape[1])
    yd = y2[idx, cols]
    td = t[idx]
    if y.ndim == 1:
        return td[:, 0], yd[:, 0]
    return td, yd


def _nan(v):
    return v is None or v != v


def _metrics_text(d, scale, unit):
    if d is None:
        return "metrics n/a"
    s2 = "n/a" if _nan(d["settling_2pct_s"]) else f"{d['settling_2pct_s'] * 1e3:.2f} ms"
    if _nan(d["overshoot"]):
        os_ = "n/a"
    else:
        os_ = f"{d['overshoot'] * scale:.3g} {unit} ({d['overshoot_pct']:.1f} %)"
    res = "n/a" if _nan(d["resolution_rms"]) else f"{d['resolution_rms'] * scale:.3g} {unit} rms"
    return f"settling 2 %: {s2}\novershoot: {os_}\nresolution: {res}"


def _read(path, truth):
    with Log(path) as log:
        sample = log.columns("/maglev/sample")
        if len(sample["t"]) == 0:
            raise ValueError(f"{path}: the log has no samples to plot")
        if truth and not log.has("/sim/truth"):
            raise ValueError(f"{path}: truth=True but the log has no /sim/truth (not a simulated run)")
        true_pose = log.columns("/sim/truth") if log.has("/sim/truth") else None
        ctrl = log.columns(log.controller_topic) if log.has(log.controller_topic) else None
        timing = timing_columns(log)
        return sample, true_pose, ctrl, timing, log.config, log.rate_hz


def _draw(fig, path, sample, true_pose, ctrl, timing, config, rate, rep, truth):
    t = sample["t"]
    panels = list(DOF_NAMES) + ["current", "dac", "timing"]
    axes = fig.subplots(len(panels), 1, sharex=True)
    ax_of = dict(zip(panels, axes))

    for name in DOF_NAMES:
        ax = ax_of[name]
        scale, unit = (1e6, "µrad") if name in ANGLES else (1e6, "µm")
        k = DOF_NAMES.index(name)
        ax.plot(*envelope(t, sample[name] * scale), color="tab:blue", lw=0.7, label="measured")
        if true_pose is not None:
            ax.plot(*envelope(true_pose["t"], true_pose[name] * scale), color="black", lw=0.9, ls="--",
                    label="truth")
        if ctrl is not None and "ref" in ctrl and np.any(ctrl["ref"][:, k] != 0):
            ax.plot(*envelope(ctrl["t"], ctrl["ref"][:, k] * scale), color="tab:green", lw=0.9, ls=":",
                    label="reference")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
        d = rep["dof"].get(name) if rep else None
        label = _metrics_text(d, scale, unit) + ("\n(true pose)" if truth and d is not None else "")
        ax.text(0.995, 0.04, label, transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                family="monospace", bbox=dict(boxstyle="round", facecolor="white", alpha=0.85, lw=0.5))

    ax = ax_of["current"]
    i_cmd = ctrl.get("i_cmd") if ctrl is not None else None
    for c, coil in enumerate(COIL_NAMES):
        ax.plot(*envelope(t, sample["i"][:, c]), color=COLORS[c], lw=0.7, label=coil)
        if i_cmd is not None:
            ax.plot(*envelope(ctrl["t"], i_cmd[:, c]), color=COLORS[c], lw=0.7, ls="--")
    ax.set_ylabel("coil current (A)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=5, framealpha=0.8,
              title="measured, commanded dashed" if i_cmd is not None else "measured", title_fontsize=7)

    ax = ax_of["dac"]
    hal = config["hal"]
    lsb_v = ChannelMap.from_config(hal).dac_lsb_v
    clamp = config["controller"]["current_loop"]["clamp_v"]
    dac_names = hal.get("dac_names") or COIL_NAMES
    for c in range(sample["dac"].shape[1]):
        ax.plot(*envelope(t, sample["dac"][:, c] * lsb_v), color=COLORS[c % len(COLORS)], lw=0.7,
                label=dac_names[c] if c < len(dac_names) else f"dac_{c}")
    for v in (clamp, -clamp):
        ax.axhline(v, color="red", lw=0.9, ls="--")
    ax.text(0.005, clamp, f" clamp ±{clamp:g} V", transform=ax.get_yaxis_transform(), color="red", fontsize=7,
            va="bottom")
    ax.set_ylabel("DAC (V)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=5, framealpha=0.8)

    ax = ax_of["timing"]
    if timing is not None and len(timing["t"]):
        ax.plot(*envelope(timing["t"], timing["lateness_us"]), color="tab:red", lw=0.7, label="lateness")
        ax.plot(*envelope(timing["t"], timing["exec_us"]), color="tab:blue", lw=0.7, label="exec")
        ax.axhline(1e6 / rate, color="gray", lw=0.8, ls=":", label=f"period {1e6 / rate:g} µs")
        ax.set_ylabel("loop timing (µs)")
        ax.legend(loc="upper right", fontsize=7, ncol=3, framealpha=0.8)
        ax.grid(True, alpha=0.3)
        ax.text(0.005, 0.92, f"lateness max {np.max(timing['lateness_us']):.1f} µs, "
                f"exec max {np.max(timing['exec_us']):.1f} µs", transform=ax.transAxes, fontsize=7, va="top")
    else:
        ax.set_ylabel("loop timing (µs)")
        ax.set_yticks([])
        ax.text(0.5, 0.5, "lockstep run: no loop timing", transform=ax.transAxes, ha="center", va="center",
                fontsize=10, color="gray")
    axes[-1].set_xlabel("t (s)")
    axes[-1].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1 / rate)

    ctrl_name = config["controller"]["type"]
    if ctrl_name == "pid" and "partition" in config["controller"]:
        ctrl_name += f" ({config['controller']['partition']})"
    duration = float(t[-1] - t[0] + 1 / rate)
    fig.suptitle(f"{os.path.basename(os.fspath(path))}  —  controller {ctrl_name}, {rate:g} Hz, "
                 f"{duration:.3f} s ({len(t)} samples)"
                 + ("" if rep else "  —  too few samples for metrics"), fontsize=11)


def plot_log(path, out_png, truth=False):
    """Draw the log at `path` into the PNG `out_png`; returns out_png.

    truth: the metrics in the pose panels from the true pose (/sim/truth) instead of
    the measured one.  Raises LogError for a log that cannot be read, ValueError for a
    bad output path or a log with nothing to plot; on failure nothing is left at out_png."""
    check_output_path(out_png, path)
    sample, true_pose, ctrl, timing, config, rate = _read(path, truth)
    try:
        rep = analyse(path, truth=truth)
    except ValueError as e:
        if isinstance(e, LogError) or "too few" not in str(e):
            raise
        rep = None                  # a handful of samples: plot them, without metrics

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 19), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    try:
        _draw(fig, path, sample, true_pose, ctrl, timing, config, rate, rep, truth)
        f, tmp = atomic_output(out_png)
        try:
            with f:
                fig.savefig(f, format="png")
            os.replace(tmp, out_png)
        except BaseException:
            os.unlink(tmp)
            raise
    finally:
        fig.clear()
    return os.fspath(out_png)
