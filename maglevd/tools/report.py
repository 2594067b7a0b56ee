"""`maglevd report FILE.mcap`: settling, overshoot, resolution per DOF, peak
currents and voltages, time at the clamp, and (with an excitation in the run)
the closed-loop frequency response and its -3 dB bandwidth.

The reference is the controllers' logged `ref`, merged across every controller
topic (maglevd.log.reader.Log.common_state), so a daemon's log with live
switches, gain changes, faults and resets reads as one run; where no controller
state was logged (`none` ran) the configured reference stands in.  The report
also gives how long each controller ran and lists the switch / gains / fault /
reset events.  In `--json` a figure that does not exist (NaN, inf) is null: the
output is strict JSON.
"""
import json
import math

import numpy as np

from hal.channels import ChannelMap
from hal.stage_names import COIL_NAMES, DOF_NAMES
from maglevd.controllers.registry import has_common_state, reference_rates
from maglevd.controllers.table import CONTROLLERS
from maglevd.log.reader import Log
from maglevd.tools import metrics, run_figures

ANGLES = ("theta", "phi", "psi")
MARKED = ("switch", "gains", "fault", "reset")       # the events a report lists and a plot marks


def marked_events(log):
    """The switch / gains / fault / reset events of an open Log as {t, kind, detail},
    detail parsed from its JSON (kept as text when it is not JSON)."""
    out = []
    for e in log.events():
        if e.get("kind") in MARKED:
            try:
                detail = json.loads(e.get("detail") or "{}")
            except ValueError:
                detail = e.get("detail")
            out.append({"t": float(e["t"]), "kind": e["kind"], "detail": detail})
    return out


def event_label(e):
    """A few words for an event of marked_events: "switch -> adaptive", "fault: travel" ..."""
    d = e["detail"] if isinstance(e["detail"], dict) else {}
    if e["kind"] == "switch":
        return f"switch -> {d.get('controller', '?')}"
    if e["kind"] == "gains":
        values = d.get("values") or {}
        return "gains " + ", ".join(f"{k.removeprefix('controller.')}={v}" for k, v in values.items())
    if e["kind"] == "fault":
        return f"fault: {d.get('cause', '?')}"
    return e["kind"]


def reference(state, config):
    """[n, 5] reference per sample: the logged one (Log.common_state's `ref`), the
    configured controller.reference where no controller state was logged."""
    ref0 = np.array([config["controller"]["reference"][name] for name in DOF_NAMES])
    return np.where(np.isnan(state["ref"]), ref0, state["ref"])


def coil_resistances(derived):
    """[5] ohms from the derived plant table (values, or the log's "value unit (how)"
    text), or None when it has none (a hardware card's log)."""
    out = []
    for name in COIL_NAMES:
        v = derived.get(f"R_{name}") if derived else None
        if v is None:
            return None
        # as the log stores it ("%.9g"), so a campaign's row and its rerun's report agree exactly
        out.append(float(f"{v[0]:.9g}") if isinstance(v, tuple) else float(str(v).split()[0]))
    return out


def transient_and_effort(t, pose, ref, coil_currents, dac_codes, config, rate, steady, resistance=None, ran=None):
    """Per DOF the transient (settling, overshoot) and the resolution at rest; per coil
    the control effort (peak and at-rest rms current and voltage, time at the clamp,
    and the I^2 R the coil dissipates at rest when its resistance is known).
    Plain arrays [n, 5] (ref NaN where no controller logged one: the configured
    reference); `steady` is the slice of samples at rest.  ran: the controller
    modules that ran (a daemon's live switch; None: the configured one): each ramps
    at its own rates (registry.reference_rates), and the fastest of them tells a
    ramp from a step.  `maglevd report` and the campaign workers
    (maglevd.campaign.run_one) both compute it here, in one compiled pass (run_figures)."""
    n = len(t)
    for name, a in (("pose", pose), ("reference", ref), ("coil currents", coil_currents), ("DAC codes", dac_codes)):
        if a.shape != (n, 5):           # the kernels index without bounds checks
            raise ValueError(f"transient_and_effort: {name} is {a.shape}, not ({n}, 5) like the time column")
    c = config["controller"]
    # a ramp at reference_rate is measured from its end (run_figures.setpoint_column); an excitation does not slew
    rates = np.max([reference_rates(config, m) for m in ran], axis=0) if ran else np.array(reference_rates(config))
    steps = np.zeros(5) if c["excitation"]["dof"] != "none" else rates / rate
    start, stop, _ = steady.indices(len(t))
    ref0 = np.array([c["reference"][name] for name in DOF_NAMES])
    dof = np.empty((5, run_figures.N_DOF_FIGURES))
    run_figures.dof_figures(t, pose, ref, ref0, steps, start, stop, dof)
    coil = np.empty((5, run_figures.N_COIL_FIGURES))
    run_figures.coil_figures(coil_currents, dac_codes, ChannelMap.from_config(config["hal"]).dac_lsb_v,
                             c["current_loop"]["clamp_v"], float(rate), start, stop, coil)
    out = {"dof": {}, "coils": {}}
    for k, name in enumerate(DOF_NAMES):
        out["dof"][name] = {name_: float(dof[k, col]) for name_, col in DOF_FIGURES}
    for k, name in enumerate(COIL_NAMES):
        out["coils"][name] = {name_: float(coil[k, col]) for name_, col in COIL_FIGURES}
        if resistance is not None:
            out["coils"][name]["rest_heating_W"] = float(coil[k, run_figures.C_REST_MEAN_SQ_I]) * resistance[k]
    return out


DOF_FIGURES = (("initial_error", run_figures.D_INITIAL), ("settling_2pct_s", run_figures.D_SETTLE_2),
               ("settling_5pct_s", run_figures.D_SETTLE_5), ("overshoot", run_figures.D_OVERSHOOT),
               ("overshoot_pct", run_figures.D_OVERSHOOT_PCT), ("resolution_rms", run_figures.D_RESOLUTION),
               ("steady_mean", run_figures.D_STEADY_MEAN))
COIL_FIGURES = (("peak_current_A", run_figures.C_PEAK_I), ("peak_voltage_V", run_figures.C_PEAK_V),
                ("rest_rms_current_A", run_figures.C_REST_RMS_I), ("rest_rms_voltage_V", run_figures.C_REST_RMS_V),
                ("rest_peak_voltage_V", run_figures.C_REST_PEAK_V),
                ("rest_noise_voltage_V", run_figures.C_REST_NOISE_V),
                ("rest_noise_current_A", run_figures.C_REST_NOISE_I), ("time_at_clamp_s", run_figures.C_CLAMP_S))


def analyse(path, truth=False, steady_fraction=0.25):
    """The report as a dict (SI units)."""
    with Log(path) as log:
        sample = log.columns("/maglev/sample")
        pose_src = log.columns("/sim/truth") if truth else sample
        state = log.common_state(("ref",))
        events = marked_events(log)
        config, rate = log.config, log.rate_hz
        resistance = coil_resistances(log.derived)
    t = sample["t"]
    if len(t) < 10:
        raise ValueError(f"{path}: only {len(t)} samples, too few to analyse")
    ref = reference(state, config)
    steady = slice(int(len(t) * (1 - steady_fraction)), len(t))
    names, first, counts = np.unique(np.where(state["controller"] == "", "none", state["controller"]),
                                     return_index=True, return_counts=True)
    ran = sorted(zip(first, names, counts))                  # in the order they first ran
    out = {"file": str(path), "samples": int(len(t)), "duration_s": float(t[-1] - t[0] + 1 / rate),
           "rate_hz": rate, "controller": config["controller"]["type"], "pose_source": "truth" if truth else "measured",
           "steady_window_s": [float(t[steady.start]), float(t[-1])],
           "controllers_s": {str(n): float(c / rate) for _, n, c in ran},
           "events": events, "dof": {}, "coils": {}}
    if config["controller"]["type"] == "pid":
        out["partition"] = config["controller"]["partition"]
    pose = np.column_stack([pose_src[name] for name in DOF_NAMES])
    modules = [c.module for c in CONTROLLERS if c.name in names and has_common_state(c.module)]
    out.update(transient_and_effort(t, pose, ref, sample["i"], sample["dac"], config, rate, steady, resistance,
                                    modules))
    exc = config["controller"]["excitation"]
    # the response from the samples a controller ran in (it generates the excitation)
    window = (t >= exc["start"]) & (t <= exc["start"] + exc["duration"]) & ~np.isnan(state["ref"][:, 0])
    if exc["dof"] != "none" and np.count_nonzero(window) >= 256:
        k = DOF_NAMES.index(exc["dof"])
        f, mag, phase, coh = metrics.frequency_response(ref[window, k], pose_src[exc["dof"]][window], rate)
        f_lo, f_hi = exc["f0_hz"], exc["f1_hz"] if exc["kind"] == "chirp" else exc["f0_hz"]
        band = (f >= f_lo) & (f <= f_hi)
        out["frequency_response"] = {
            "dof": exc["dof"], "bandwidth_3db_hz": metrics.bandwidth_3db(f, mag, coh, f_lo, f_hi),
            "f_hz": f[band].tolist(), "magnitude": mag[band].tolist(), "phase_deg": phase[band].tolist(),
            "coherence": coh[band].tolist()}
    return out


def _fmt(name, v):
    """mm or mrad, as paper 000 Table II."""
    if v != v:      # NaN
        return "      n/a"
    return f"{v * 1e3:9.4f}"


def format_text(rep):
    lines = [f"{rep['file']}: {rep['samples']} samples at {rep['rate_hz']:.0f} Hz, controller "
             f"{rep['controller']}{' (' + rep['partition'] + ')' if 'partition' in rep else ''}, "
             f"{rep['pose_source']} pose; steady state from {rep['steady_window_s'][0]:.3f} s",
             "DOF      unit   initial   settle2%  settle5%  overshoot  over%   resolution(rms)",
             ]
    for name, d in rep["dof"].items():
        unit = "mrad" if name in ANGLES else "mm"
        s2 = "n/a" if d["settling_2pct_s"] != d["settling_2pct_s"] else f"{d['settling_2pct_s']:.4f}"
        s5 = "n/a" if d["settling_5pct_s"] != d["settling_5pct_s"] else f"{d['settling_5pct_s']:.4f}"
        lines.append(f"{name:7s} {unit:5s} {_fmt(name, d['initial_error'])}  {s2:>8s}  {s5:>8s} "
                     f"{_fmt(name, d['overshoot'])}  {d['overshoot_pct']:6.1f}  {_fmt(name, d['resolution_rms'])}"
                     .replace("   nan", "   n/a"))
    lines.append("coil   peak A   peak V   at clamp (s)   at rest: rms A   rms V   I^2R W")
    for name, c in rep["coils"].items():
        heat = f"{c['rest_heating_W']:8.4f}" if "rest_heating_W" in c else "     n/a"
        lines.append(f"{name:5s} {c['peak_current_A']:7.3f}  {c['peak_voltage_V']:7.3f}  {c['time_at_clamp_s']:8.4f}"
                     f"       {c['rest_rms_current_A']:14.4f} {c['rest_rms_voltage_V']:7.4f} {heat}")
    fr = rep.get("frequency_response")
    if fr:
        bw = fr["bandwidth_3db_hz"]
        lines.append(f"closed-loop response on {fr['dof']}: -3 dB bandwidth "
                     f"{'n/a (no crossing in the excited band)' if bw != bw else f'{bw:.1f} Hz'}")
    if len(rep["controllers_s"]) > 1 or rep["events"]:
        lines.append("controllers: " + ", ".join(f"{n} {s:.4f} s" for n, s in rep["controllers_s"].items()))
    for e in rep["events"]:
        lines.append(f"  {e['t']:10.4f} s  {event_label(e)}")
    return "\n".join(lines)


def _strict(v):
    """v with every non-finite float replaced by None (JSON null)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_strict(x) for x in v]
    return v


def report_json(rep):
    """The report as strict JSON (RFC 8259): NaN and inf are null."""
    return json.dumps(_strict(rep), indent=1, allow_nan=False)
