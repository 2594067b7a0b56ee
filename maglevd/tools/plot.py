"""One PNG overview of a maglevd log, readable at a glance.

Two columns of panels, each column sharing its time axis: the whole log on the
left, and on the right a zoom on its first transient (the initial transient up
to 1.5 x its longest 2 % settling time, else the first excitation of the
reference, else the first event: `zoom_window`).  The rows:
    X, theta, Z, phi, psi   measured pose (µm, µrad), the true pose dashed when the
                            log has /sim/truth, the reference dotted when it moves;
                            a text box with the report's settling (2 %), overshoot
                            and resolution for that DOF (maglevd.tools.report.analyse)
    coil currents           one line per coil: measured, and commanded (dashed, same
                            colour) where a controller logged i_cmd
    DAC volts               one line per DAC channel (hal.dac_names), with the
                            amplifier clamp ±clamp_v
    loop timing             lateness / execution time (µs) from /maglev/timing;
                            lockstep (sim) runs have none, and the panel says so
Every panel marks the switch, gains, fault and reset events as vertical lines,
labelled in the top row.  The reference and commands come from every controller
topic (maglevd.log.reader.Log.common_state), so a daemon's log with live
switches plots as one run.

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
from maglevd.tools import metrics
from maglevd.tools.export import atomic_output, timing_columns
from maglevd.tools.output_path import check_output_path
from maglevd.tools.report import analyse, event_label, marked_events, reference

MAX_POINTS = 5000                   # per drawn line
ANGLES = ("theta", "phi", "psi")
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
EVENT_COLORS = {"switch": "tab:purple", "gains": "tab:olive", "fault": "red", "reset": "tab:green"}
PANELS = DOF_NAMES + ("current", "dac", "timing")
MIN_ZOOM_SAMPLES = 50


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
    i_min = base + np.argmin(np.where(np.isnan(body), np.inf, body), axis=1)       # NaN (no value): skipped
    i_max = base + np.argmax(np.where(np.isnan(body), -np.inf, body), axis=1)
    idx = np.stack([np.minimum(i_min, i_max), np.maximum(i_min, i_max)], axis=1).reshape(2 * nb, -1)
    if nb * per < n:                # the last, partial bucket
        tail = y2[nb * per:]
        lo = nb * per + np.argmin(np.where(np.isnan(tail), np.inf, tail), axis=0)
        hi = nb * per + np.argmax(np.where(np.isnan(tail), -np.inf, tail), axis=0)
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
    """Everything the figure draws, as a dict."""
    with Log(path) as log:
        sample = log.columns("/maglev/sample")
        if len(sample["t"]) == 0:
            raise ValueError(f"{path}: the log has no samples to plot")
        if truth and not log.has("/sim/truth"):
            raise ValueError(f"{path}: truth=True but the log has no /sim/truth (not a simulated run)")
        return {"sample": sample, "true_pose": log.columns("/sim/truth") if log.has("/sim/truth") else None,
                "state": log.common_state(("ref", "i_cmd")), "timing": timing_columns(log),
                "events": marked_events(log), "config": log.config, "rate": log.rate_hz}


def zoom_window(t, error, config, events, rate):
    """(t0, t1, what) of the zoom column.  error: [n, 5] pose - reference.

    The initial transient when a DOF starts off its reference (further than ten times
    its noise before the first event): from the start to 1.5 x the longest 2 % settling
    time before that event; else the first excitation of the reference, else the first
    event, else the log's first tenth.  At least MIN_ZOOM_SAMPLES samples, within the log."""
    start, end = float(t[0]), float(t[-1])
    tenth = max((end - start) / 10, MIN_ZOOM_SAMPLES / rate)
    n = int(np.searchsorted(t, events[0]["t"])) if events else len(t)
    n = n if n >= MIN_ZOOM_SAMPLES else len(t)          # the run before the first event
    e = error[:n]
    excited = np.abs(e[0]) > 10 * np.std(e[3 * n // 4:], axis=0)
    exc = config["controller"]["excitation"]
    if excited.any():
        settle = [metrics.settling_time(t[:n], e[:, k], 0.02) for k in np.flatnonzero(excited)]
        settle = [s for s in settle if not _nan(s)]
        t0, length, what = start, 1.5 * max(settle) if settle else t[n - 1] - start, "initial transient"
    elif exc["dof"] != "none" and start <= exc["start"] < end:
        length = min(exc["duration"], tenth)
        t0, what = exc["start"] - 0.1 * length, f"excitation on {exc['dof']}"
    elif events:
        t0, length, what = events[0]["t"] - 0.1 * tenth, tenth, event_label(events[0])
    else:
        t0, length, what = start, tenth, "start"
    length = max(length, MIN_ZOOM_SAMPLES / rate)
    t0 = min(max(t0, start), max(end - length, start))
    return t0, t0 + length, what


def _window(t, t0, t1):
    """The slice of the sorted times t within [t0, t1]."""
    return slice(int(np.searchsorted(t, t0, "left")), int(np.searchsorted(t, t1, "right")))


def _mark_events(ax, events, label):
    for e in events:
        ax.axvline(e["t"], color=EVENT_COLORS[e["kind"]], lw=0.9, ls="-.", alpha=0.8, gid=f"event:{e['kind']}")
        if label:
            ax.text(e["t"], 0.98, " " + event_label(e), transform=ax.get_xaxis_transform(), rotation=90,
                    ha="left", va="top", fontsize=6.5, color=EVENT_COLORS[e["kind"]], clip_on=True)


def _draw_pose(ax, name, d, sl, full):
    scale, unit = (1e6, "µrad") if name in ANGLES else (1e6, "µm")
    k = DOF_NAMES.index(name)
    t = d["sample"]["t"][sl]
    ax.plot(*envelope(t, d["sample"][name][sl] * scale), color="tab:blue", lw=0.7, label="measured")
    if d["true_pose"] is not None:
        ax.plot(*envelope(t, d["true_pose"][name][sl] * scale), color="black", lw=0.9, ls="--", label="truth")
    ref = d["state"]["ref"][sl, k]
    if np.any(np.nan_to_num(d["state"]["ref"][:, k]) != 0):
        ax.plot(*envelope(t, ref * scale), color="tab:green", lw=0.9, ls=":", label="reference")
    ax.set_ylabel(f"{name} ({unit})")
    if full:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
        dof = d["rep"]["dof"].get(name) if d["rep"] else None
        label = _metrics_text(dof, scale, unit) + ("\n(true pose)" if d["truth"] and dof is not None else "")
        ax.text(0.995, 0.04, label, transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                family="monospace", bbox=dict(boxstyle="round", facecolor="white", alpha=0.85, lw=0.5))


def _draw_current(ax, d, sl, full):
    t = d["sample"]["t"][sl]
    i_cmd = d["state"]["i_cmd"][sl]
    commanded = bool(np.any(~np.isnan(d["state"]["i_cmd"][:, 0])))
    for c, coil in enumerate(COIL_NAMES):
        ax.plot(*envelope(t, d["sample"]["i"][sl, c]), color=COLORS[c], lw=0.7, label=coil, gid=f"coil:{coil}")
        if commanded:
            ax.plot(*envelope(t, i_cmd[:, c]), color=COLORS[c], lw=0.7, ls="--", gid=f"coil_cmd:{coil}")
    ax.set_ylabel("coil current (A)")
    if full:
        ax.legend(loc="upper right", fontsize=7, ncol=5, framealpha=0.8,
                  title="measured, commanded dashed" if commanded else "measured", title_fontsize=7)


def _draw_dac(ax, d, sl, full):
    t = d["sample"]["t"][sl]
    hal = d["config"]["hal"]
    lsb_v = ChannelMap.from_config(hal).dac_lsb_v
    clamp = d["config"]["controller"]["current_loop"]["clamp_v"]
    names = hal["dac_names"]
    for c in range(d["sample"]["dac"].shape[1]):
        ax.plot(*envelope(t, d["sample"]["dac"][sl, c] * lsb_v), color=COLORS[c % len(COLORS)], lw=0.7,
                label=names[c], gid=f"dac:{names[c]}")
    for v in (clamp, -clamp):
        ax.axhline(v, color="red", lw=0.9, ls="--")
    ax.set_ylabel("DAC (V)")
    if full:
        ax.text(0.005, clamp, f" clamp ±{clamp:g} V", transform=ax.get_yaxis_transform(), color="red",
                fontsize=7, va="bottom")
        ax.legend(loc="upper right", fontsize=7, ncol=5, framealpha=0.8)


def _draw_timing(ax, d, t0, t1, full):
    timing, rate = d["timing"], d["rate"]
    ax.set_ylabel("loop timing (µs)")
    if timing is None or not len(timing["t"]):
        ax.set_yticks([])
        if full:
            ax.text(0.5, 0.5, "lockstep run: no loop timing", transform=ax.transAxes, ha="center", va="center",
                    fontsize=10, color="gray")
        return
    sl = _window(timing["t"], t0, t1)
    ax.plot(*envelope(timing["t"][sl], timing["lateness_us"][sl]), color="tab:red", lw=0.7, label="lateness")
    ax.plot(*envelope(timing["t"][sl], timing["exec_us"][sl]), color="tab:blue", lw=0.7, label="exec")
    ax.axhline(1e6 / rate, color="gray", lw=0.8, ls=":", label=f"period {1e6 / rate:g} µs")
    if full:
        ax.legend(loc="upper right", fontsize=7, ncol=3, framealpha=0.8)
        ax.text(0.005, 0.92, f"lateness max {np.max(timing['lateness_us']):.1f} µs, "
                f"exec max {np.max(timing['exec_us']):.1f} µs", transform=ax.transAxes, fontsize=7, va="top")


def _draw(fig, path, d):
    t, rate, config = d["sample"]["t"], d["rate"], d["config"]
    axes = fig.subplots(len(PANELS), 2, sharex="col", gridspec_kw={"width_ratios": (3, 1)})
    pose = np.stack([d["sample"][name] for name in DOF_NAMES], axis=1)
    z0, z1, what = zoom_window(t, pose - reference(d["state"], config), config, d["events"], rate)
    t_end = t[-1] if t[-1] > t[0] else t[0] + 1 / rate
    for col, (t0, t1) in enumerate(((t[0], t_end), (z0, z1))):
        full = col == 0
        sl = slice(None) if full else _window(t, t0, t1)
        shown = [e for e in d["events"] if t0 <= e["t"] <= t1]
        for row, name in enumerate(PANELS):
            ax = axes[row, col]
            ax.set_label(name if full else name + ":zoom")
            if name in DOF_NAMES:
                _draw_pose(ax, name, d, sl, full)
            elif name == "current":
                _draw_current(ax, d, sl, full)
            elif name == "dac":
                _draw_dac(ax, d, sl, full)
            else:
                _draw_timing(ax, d, t0, t1, full)
            ax.grid(True, alpha=0.3)
            _mark_events(ax, shown, label=row == 0)
        axes[-1, col].set_xlabel("t (s)")
        axes[-1, col].set_xlim(t0, t1)
    axes[0, 1].set_title(f"zoom: {what}, {z0:.4f} - {z1:.4f} s", fontsize=9)

    ctrl_name = config["controller"]["type"]
    if ctrl_name == "pid" and "partition" in config["controller"]:
        ctrl_name += f" ({config['controller']['partition']})"
    switches = sum(e["kind"] == "switch" for e in d["events"])
    duration = float(t[-1] - t[0] + 1 / rate)
    fig.suptitle(f"{os.path.basename(os.fspath(path))}  —  controller {ctrl_name}"
                 + (f" then {switches} switch{'es' if switches > 1 else ''}" if switches else "")
                 + f", {rate:g} Hz, {duration:.3f} s ({len(t)} samples)"
                 + ("" if d["rep"] else "  —  too few samples for metrics"), fontsize=11)


def figure(path, truth=False):
    """The drawn matplotlib Figure of the log at `path` (on an Agg canvas, not registered
    with pyplot); its axes are labelled by panel (PANELS, "<panel>:zoom" on the right)."""
    d = _read(path, truth)
    try:
        d["rep"] = analyse(path, truth=truth)
    except ValueError as e:
        if isinstance(e, LogError) or "too few" not in str(e):
            raise
        d["rep"] = None             # a handful of samples: plot them, without metrics
    d["truth"] = truth

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(17, 19), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    _draw(fig, path, d)
    return fig


def plot_log(path, out_png, truth=False):
    """Draw the log at `path` into the PNG `out_png`; returns out_png.

    truth: the metrics in the pose panels from the true pose (/sim/truth) instead of
    the measured one.  Raises LogError for a log that cannot be read, ValueError for a
    bad output path or a log with nothing to plot; on failure nothing is left at out_png."""
    check_output_path(out_png, path)
    fig = figure(path, truth)
    try:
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
