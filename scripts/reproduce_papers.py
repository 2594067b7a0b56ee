"""Reproduce the papers' figures on the nonlinear simulated stage, side by side.

1. Paper 000 Table II: the transient of Fig. 16 (configs/table2.yaml) and of
   Fig. 18 with the 250 g payload, for each controller: settling (2 % band of
   the initial error), overshoot and resolution per DOF.
2. The payload from the Table II offsets, up to 90 % of the actuators' static
   limit (printed, at the operating point and at the initial pose), for each
   controller's default design: settling per DOF and its ratio to the empty
   figure, and the fault if any; and the largest payload whose every DOF
   settles within 2x its empty figure (bisected to 2.5 g).
3. Paper 001: closed-loop -3 dB bandwidth of each DOF, from a chirp on that
   DOF's reference (small amplitude, at rest), for the kinematic and the
   naive partition (and the adaptive controller for comparison).

Every figure goes through the real pipeline: `maglevd sim` logs to MCAP,
`maglevd report` reads it back.  Settling and overshoot use the simulator's
true pose (what the carrier did); resolution is the measured pose's rms over
the last 25 % (what the sensors could show, as on the real stage).

    python scripts/reproduce_papers.py [--quick]
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from hal.stage_names import DOF_NAMES  # noqa: E402
from maglevd.config.loader import apply_override, load, read_yaml  # noqa: E402
from maglevd.tools.offline_sim import run_sim  # noqa: E402
from maglevd.tools.report import analyse  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOFS = DOF_NAMES
PAPER000 = {  # Table II, "hereby developed system": settling s, overshoot (mm | mrad), resolution (mm | mrad)
    "settling": (0.11, 0.13, 0.13, 0.06, 0.12),
    "overshoot": (0.1, 0.33, 0.15, 0.19, 0.0),
    "resolution": (1.4e-3, 0.05, 1.1e-3, 0.05, 0.03),
}
PAPER001_BW = (53.15, 50.93, 46.95, 53.63, 41.38)   # Hz, kinematic partition, 2.5 kHz; order not stated
# (label, a config whose controller section is used, overrides); the scenario is configs/table2.yaml
# round one's controllers: rates from the velocity filter, the error from the measured pose,
# each coil clipped alone, the reference a step, the PID always integrating (and the adaptive
# law's slower v3, its v1 and no hold of its estimates while a coil is at its limit)
ROUND_ONE = {"controller.rates": "filter", "controller.observer.pose": "measured",
             "controller.allocation.enabled": False, "controller.reference_rate.X": 0.0,
             "controller.reference_rate.Z": 0.0,
             "controller.reference_rate.phi": 0.0, "controller.reference_rate.psi": 0.0,
             "controller.pid.kinematic.integration_band": [0.0] * 5}
CONTROLLERS = [
    ("adaptive", None, {"controller.type": "adaptive"}),
    ("adaptive, round one", None, dict(ROUND_ONE, **{"controller.type": "adaptive",
                                                      "controller.adaptive.gamma.v3": 1e4,
                                                      "controller.adaptive.gamma.v1": 25.0,
                                                      "controller.adaptive.gamma.v5": 120.0,
                                                      "controller.adaptive.load_gain_start": 1.0,
                                                      "controller.adaptive.hold_when_saturated": False})),
    ("adaptive, paper gains", "configs/paper000.yaml", {}),
    ("adaptive fast", "configs/adaptive_fast.yaml", {}),
    ("pid kinematic", None, {"controller.type": "pid", "controller.partition": "kinematic"}),
    ("pid kinematic, round one", None, dict(ROUND_ONE, **{"controller.type": "pid"})),
    ("pid fast", "configs/pid_fast.yaml", {}),
    ("pid lqr", "configs/pid_lqr.yaml", {}),
    ("pid kinematic 100 Hz", "configs/pid_100hz.yaml", {}),
    ("pid naive", None, {"controller.type": "pid", "controller.partition": "naive"}),
]
CHIRP_AMPLITUDE = {"X": 5e-6, "theta": 5e-5, "Z": 5e-6, "phi": 5e-5, "psi": 5e-5}


def _config(scenario, controller_file, overrides):
    config = load(os.path.join(REPO, scenario))
    if controller_file:
        with open(os.path.join(REPO, controller_file)) as f:
            apply_override(config, "controller", read_yaml(f.read())["controller"], controller_file)
    for key, value in overrides.items():
        apply_override(config, key, value, "reproduce_papers")
    return config


def _run(scenario, controller_file, overrides, duration, workdir, name):
    config = _config(scenario, controller_file, overrides)
    path = os.path.join(workdir, name + ".mcap")
    run_sim(config, duration, path, progress=False)
    return path


def _fmt(v, scale=1e3, width=7, digits=3):
    return f"{'n/a':>{width}}" if v != v else f"{v * scale:>{width}.{digits}f}"


def table2(workdir, duration):
    print("Paper 000 Table II vs ours (nonlinear plant, 20 kHz).  Units: s | mm or mrad")
    print("settling = 2 % band; overshoot past zero; resolution = rms of the measured pose, last 25 %")
    header = "                           " + "".join(f"{d:>22s}" for d in DOFS)
    print(header)
    print("                           " + "".join(f"{'settle  over   resol':>22s}" for _ in DOFS))
    row = "paper 000 (experiment)     "
    for k in range(5):
        row += f"  {PAPER000['settling'][k]:6.3f}{PAPER000['overshoot'][k]:6.3f}{PAPER000['resolution'][k]:8.4f}"
    print(row)
    results = {}
    for payload in (0.0, 0.25):
        for label, cfg, overrides in CONTROLLERS:
            # the controllers alone (the safety monitor would stop the naive partition's payload transient)
            ov = dict(overrides, **{"plant.payload_mass": payload, "safety.enabled": False})
            name = f"t2_{label.replace(' ', '_').replace(',', '')}_{payload}"
            path = _run("configs/table2.yaml", cfg, ov, duration, workdir, name)
            truth = analyse(path, truth=True)
            measured = analyse(path)
            results[(label, payload)] = (truth, measured)
            row = f"{label + (' +250 g' if payload else ''):27s}"
            for d in DOFS:
                t, m = truth["dof"][d], measured["dof"][d]
                row += f"  {_fmt(t['settling_2pct_s'], 1, 6)}{_fmt(t['overshoot'], 1e3, 6)}{_fmt(m['resolution_rms'], 1e3, 8, 4)}"
            print(row)
    return results


def effort_at_rest(results):
    """The control effort at rest beside the transient figures: the last 25 % of each
    Table II run (maglevd report's at-rest window), amplifier input volts from the DAC codes."""
    print()
    print("Control effort (maglevd report): at rest (last 25 % of each run above) the rms and the peak amplifier "
          "input V per coil, the rms coil current (with a payload: mostly its static load) and the coils' I^2R; over "
          "the whole run the time any coil spent at the clamp")
    print(f"{'':27s}{'rms V  I1    I2    IA    IC    ID':>36s} {'rest peak V':>12s} {'rms mA  I1   I2   IA   IC   ID':>32s} "
          f"{'clamp s':>8s} {'I^2R W':>7s}")
    for (label, payload), (_, measured) in results.items():
        c = measured["coils"]
        coils = list(c)
        heat = sum(c[n].get("rest_heating_W", float("nan")) for n in coils)
        volts = "".join(f"{c[n]['rest_rms_voltage_V']:6.2f}" for n in coils)
        amps = "".join(f"{1e3 * c[n]['rest_rms_current_A']:5.0f}" for n in coils)
        peak = max(c[n]["rest_peak_voltage_V"] for n in coils)
        clamp = sum(c[n]["time_at_clamp_s"] for n in coils)
        print(f"{label + (' +250 g' if payload else ''):27s}{volts}      {peak:7.2f}       {amps} {clamp:8.4f} {heat:7.3f}")


PAYLOADS_KG = (0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4)
SETTLE_PAYLOADS_KG = (0.0, 0.25, 0.35, 0.4)      # sim_plant.fastest_settle: about 8 s each
RATIO_TARGET = 2.0          # issue 13: loaded settling within 2x the empty figures
BISECT_TOLERANCE_KG = 0.0025


def largest_within(within, lo, hi, tolerance):
    """The largest payload between lo, where within(kg) holds, and hi, where it
    does not, to `tolerance` kg by bisection (within taken as monotone)."""
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if within(mid) else (lo, mid)
    return lo


def payloads(workdir, duration):
    """Settling per DOF from the Table II offsets at each payload, and its ratio to the empty figure."""
    import numpy as np
    from sim_plant.static_load import limits_at_rest_and_start
    config = _config("configs/table2.yaml", None, {})
    (kg, coil), (kg0, coil0) = limits_at_rest_and_start(config["plant"],
                                                        config["controller"]["current_loop"]["current_limit"])
    print()
    print(f"Payload from the Table II offsets.  Static limit of the actuators (sim_plant.static_load): {kg:.3f} kg at "
          f"the operating point ({coil} at its limit), 90 % = {0.9 * kg:.3f} kg; {kg0:.3f} kg at the Table II initial "
          f"pose ({coil0}): a heavier payload cannot be held there and falls until the gaps close")
    print("2 % settling, true pose, s (ratio to the empty figure); fault")
    print(f"{'':27s}" + "".join(f"{d:>14s}" for d in DOFS))

    def settling(ctl, m):
        """(settling per DOF, fault cause) of the Table II transient with payload m."""
        path = _run("configs/table2.yaml", None, {"controller.type": ctl, "plant.payload_mass": m}, duration,
                    workdir, f"pay_{ctl}_{m}")
        rep = analyse(path, truth=True)
        fault = next((e["detail"].get("cause") for e in rep["events"] if e["kind"] == "fault"), "none")
        return np.array([rep["dof"][d]["settling_2pct_s"] for d in DOFS]), fault

    def meets(settle, fault, empty):
        """Held without a fault, every DOF within RATIO_TARGET of its empty settling."""
        return fault == "none" and bool(np.all(settle <= RATIO_TARGET * empty))

    largest = {}
    for ctl in ("pid", "adaptive"):
        empty, held = None, []
        for m in PAYLOADS_KG:
            settle, fault = settling(ctl, m)
            empty = settle if empty is None else empty
            held.append(meets(settle, fault, empty))
            print(f"{ctl + f' {m:.2f} kg':27s}" + "".join(f"{s_:8.3f} ({s_ / e:3.1f}x)" for s_, e in zip(settle, empty))
                  + f"  {fault}")
        if all(held):
            largest[ctl] = PAYLOADS_KG[-1]
            continue
        miss = held.index(False)            # the sweep brackets the bisection
        if miss == 0:                       # the empty run itself faulted or never settled
            largest[ctl] = 0.0
            continue
        largest[ctl] = largest_within(lambda m, ctl=ctl, empty=empty: meets(*settling(ctl, m), empty),
                                      PAYLOADS_KG[miss - 1], PAYLOADS_KG[miss], BISECT_TOLERANCE_KG)
    print(f"the largest payload settling within {RATIO_TARGET:g}x its empty figures on every DOF, without a fault "
          f"(bisected to {BISECT_TOLERANCE_KG * 1e3:g} g; {PAYLOADS_KG[-1]:.2f} if every payload swept does), kg "
          f"(share of the limit at the operating point / at the initial pose):")
    print("".join(f"{'':27s}{ctl:9s}{m:7.4f}  ({m / kg:.0%} / {m / kg0:.0%})\n" for ctl, m in largest.items()), end="")
    from sim_plant.fastest_move import fastest_vertical_move
    z0 = config["plant"]["initial"]["Z"]
    fastest = [fastest_vertical_move(config["plant"], config["controller"]["current_loop"]["current_limit"], m, z0)
               for m in PAYLOADS_KG]
    print(f"the fastest Z move the coils allow from +{z0 * 1e3:.2f} mm to rest at 0, the other DOFs held still "
          f"(sim_plant.fastest_move: bang-bang within the current limits), s:")
    print(f"{'':27s}" + "".join(f"{m:7.2f} kg" for m in PAYLOADS_KG))
    print(f"{'':27s}" + "".join("       -  " if t is None else f"{t:10.4f}" for t in fastest))
    from sim_plant.fastest_settle import fastest_settle
    cl = config["controller"]["current_loop"]
    print("the fastest the coils can settle Z and psi into their 2 % bands from the Table II pose, every DOF free "
          "to move within its offset (sim_plant.fastest_settle: LP on the linearised plant, 1 ms steps; "
          "an estimate, not a bound), s (plan's largest model residual, m/s^2):")
    print(f"{'':27s}" + "".join(f"{m:7.2f} kg" for m in SETTLE_PAYLOADS_KG))
    settle = [fastest_settle(config["plant"], cl["current_limit"], cl["clamp_v"] * cl["amplifier_gain"],
                             cl["coil_inductance"], m) for m in SETTLE_PAYLOADS_KG]
    print(f"{'':27s}" + "".join("       -  " if r is None else f"{r[0]:10.4f}" for r in settle))
    print(f"{'':27s}" + "".join("          " if r is None else f"{'(' + format(r[1], '.2f') + ')':>10s}"
                                for r in settle))


def bandwidths(workdir, duration):
    print()
    print("Paper 001 closed-loop -3 dB bandwidth (Hz) vs ours: log chirp 1-1000 Hz on each DOF's reference")
    print(f"{'':27s}" + "".join(f"{d:>9s}" for d in DOFS))
    print(f"{'paper 001 kinematic 2.5kHz':27s}" + "".join(f"{b:9.2f}" for b in PAPER001_BW) + "   (DOF order not stated)")
    print(f"{'paper 001 naive':27s}" + f"{'':>9s}" * 2 + "  2.7 Hz on the sensor 3 loop; 66 Hz on sensor 1")
    out = {}
    for label, cfg, partition_over in CONTROLLERS:
        if label == "adaptive, paper gains":
            continue
        row = f"{label:27s}"
        for d in DOFS:
            ov = dict(partition_over)
            ov.update({"controller.excitation.dof": d, "controller.excitation.kind": "chirp",
                       "controller.excitation.amplitude": CHIRP_AMPLITUDE[d], "controller.excitation.f0_hz": 1.0,
                       "controller.excitation.f1_hz": 1000.0, "controller.excitation.start": 0.1,
                       "controller.excitation.duration": duration - 0.1})
            for dd in DOFS:
                ov[f"plant.initial.{dd}"] = 0.0
            path = _run("configs/default.yaml", cfg, ov, duration, workdir, f"bw_{label.replace(' ', '_')}_{d}")
            fr = analyse(path, truth=True)["frequency_response"]
            out[(label, d)] = fr["bandwidth_3db_hz"]
            row += f"{_fmt(fr['bandwidth_3db_hz'], 1, 9, 1)}"
        print(row)
    return out


def margins():
    """The kinematic PID designs, and the adaptive ones frozen at their nominal estimates,
    on the linear model (maglevd.design.modal_loop, python-control): per DOF the gain
    margins up and down and the phase margin, broken at the plant input one loop at a
    time, and the -3 dB bandwidth."""
    import warnings
    from maglevd.design.modal_loop import adaptive_design_figures, pid_design_figures
    print()
    print("Linear-model margins (broken at the plant input, one loop at a time; the adaptive law at its "
          "nominal estimates, modal_loop.adaptive_equivalent_pid): gain margin up / down dB, phase margin deg, "
          "-3 dB Hz")
    print(f"{'':27s}" + "".join(f"{d:>22s}" for d in DOFS))
    for label, cfg, overrides in CONTROLLERS:
        config = _config("configs/default.yaml", cfg, overrides)
        kind = config["controller"]["type"]
        if kind == "pid" and config["controller"]["partition"] != "kinematic":
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loops, _ = (adaptive_design_figures if kind == "adaptive" else pid_design_figures)(config)
        print(f"{label:27s}" + "".join(f"  {f['gm_up_db']:5.1f}/{f['gm_down_db']:4.1f} {f['pm_deg']:4.0f} "
                                       f"{f['bandwidth_hz']:5.0f}" for f in loops))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        effort_at_rest(table2(d, 0.4 if a.quick else 0.8))
        payloads(d, 0.4 if a.quick else 0.5)
        bandwidths(d, 1.2 if a.quick else 2.1)
    margins()


if __name__ == "__main__":
    main()
