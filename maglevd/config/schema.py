"""Every configuration key maglevd accepts: default, type, unit, bounds.

The schema is data: nested dicts whose leaves are ``Param``.  SI units unless
the key says otherwise (``rate_hz``, ``range_v``).  Where the value is derived
when left null, the derivation is in sim_plant/build.py.
"""
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Param:
    default: Any
    kind: str                 # float | int | bool | str | floats | events
    unit: str = ""
    doc: str = ""
    min: float | None = None  # inclusive
    max: float | None = None  # inclusive
    gt: float | None = None   # exclusive lower bound
    length: int | None = None
    choices: tuple = ()
    nullable: bool = False


def _pos(default, unit, doc, **kw):
    return Param(default, "float", unit, doc, gt=0.0, **kw)


POSE = ("X", "theta", "Z", "phi", "psi")

# Controller defaults from scripts/design_gains.py on the nominal plant
# (--f-pid 60 --zeta 1.0 --beta 0.3 pole placement; the adaptive initial
# estimates are the model)
NOMINAL_R = [47.09, 47.09, 16.03, 8.017, 8.017]
NOMINAL_L = [0.03234, 0.03234, 0.007503, 0.003752, 0.003752]
PID_KP = [9733.2, 1521.8, 3.7846e+05, 18044, 38430]
PID_KI = [6.8475e+05, 1.0737e+05, 2.6879e+07, 1.282e+06, 2.7239e+06]
PID_KD = [36.938, 5.7921, 1450, 69.156, 146.94]
NAIVE_KP = [7029.3, 1.5334e+05, 7029.3, 1.1897e+05, 1.238e+05]
NAIVE_KI = [4.9525e+05, 1.0892e+07, 4.9525e+05, 8.4415e+06, 8.7847e+06]
NAIVE_KD = [26.716, 587.59, 26.716, 455.37, 473.89]
ADAPTIVE_INITIAL = {
    "a11": 45.916, "b11": 0.042601, "v1": 0.0, "a22": 2.7549, "b22": 0.00668, "v2": 0.0,
    "DA_Z": 1802.4, "DA_phi": 92.14, "DA_psi": 104.49, "DB_Z": 1.6722, "DB_phi": 0.079757, "DB_psi": 0.16946,
    "v3": 0.0, "v4": 0.0, "v5": 0.0,
    "a31": 0.0, "a32": 0.0, "a41": -234.35, "a42": 0.0, "a43": 0.0, "a45": 0.0, "a46": 0.0, "a47": 0.0,
    "a48": 0.0, "a49": 0.0, "a51": 0.0, "a52": 0.0,
}
ADAPTIVE_GAMMA = {        # tuned on configs/table2.yaml (empty and 250 g), see the issue notes
    "a11": 1e3, "b11": 1e-4, "v1": 25.0, "a22": 10.0, "b22": 1e-5, "v2": 4.0,
    "DA_Z": 1e4, "DA_phi": 100.0, "DA_psi": 100.0, "DB_Z": 0.01, "DB_phi": 5e-4, "DB_psi": 1e-3,
    "v3": 1e4, "v4": 60.0, "v5": 120.0,
    "a31": 0.0, "a32": 0.0, "a41": 100.0, "a42": 0.0, "a43": 0.0, "a45": 0.0, "a46": 0.0, "a47": 0.0,
    "a48": 0.0, "a49": 0.0, "a51": 0.0, "a52": 0.0,
}

SCHEMA = {
    "loop": {
        "rate_hz": Param(20000.0, "float", "Hz", "control loop rate", gt=0.0, max=100000.0),
    },
    "controller": {
        "type": Param("none", "str", "", "controller kernel", choices=("none", "pid", "adaptive")),
        "partition": Param("kinematic", "str", "", "pid: modal loops (kinematic) or sensor-nearest-coil loops "
                           "(naive), paper 001", choices=("kinematic", "naive")),
        "velocity_filter": {
            "frequency_hz": _pos(500.0, "Hz", "natural frequency of the pose-rate filter (1 kHz passes so much "
                                 "sensor noise that the amplifiers sit at the clamp: 3x the DAC rms)"),
            "damping": _pos(0.7, "", "damping ratio of the pose-rate filter"),
        },
        "current_loop": {
            "bandwidth_hz": _pos(1000.0, "Hz", "closed-loop bandwidth of each coil's PI"),
            "coil_resistance": Param(NOMINAL_R, "floats", "ohm", "the loop's model of R (I1 I2 IA IC ID)",
                                     length=5, gt=0.0),
            "coil_inductance": Param(NOMINAL_L, "floats", "H", "the loop's model of L", length=5, gt=0.0),
            "amplifier_gain": _pos(5.0, "V/V", "the loop's model of K_A"),
            "clamp_v": _pos(9.0, "V", "amplifier input limit the loop respects"),
            "current_limit": Param([0.9, 0.9, 2.7, 5.4, 5.4], "floats", "A", "coil current command limits",
                                   length=5, gt=0.0),
        },
        "reference": {name: Param(0.0, "float", "rad" if name in ("theta", "phi", "psi") else "m",
                                  "reference pose", min=-2e-3, max=2e-3) for name in POSE},
        "excitation": {
            "dof": Param("none", "str", "", "DOF the reference excitation is added to", choices=("none",) + POSE),
            "kind": Param("chirp", "str", "", "logarithmic chirp f0->f1, or sine at f0", choices=("chirp", "sine")),
            "amplitude": Param(1.0e-5, "float", "m or rad", "", min=0.0, max=1e-3),
            "f0_hz": _pos(1.0, "Hz", ""),
            "f1_hz": _pos(500.0, "Hz", ""),
            "start": Param(0.2, "float", "s", "", min=0.0),
            "duration": _pos(2.0, "s", ""),
        },
        "pid": {
            "kinematic": {       # modal loops; u in paper 000's modal amperes per m or rad
                "kp": Param(PID_KP, "floats", "A/m, A/rad", "X theta Z phi psi", length=5, min=0.0),
                "ki": Param(PID_KI, "floats", "A/(m s)", "", length=5, min=0.0),
                "kd": Param(PID_KD, "floats", "A s/m", "", length=5, min=0.0),
                "z_max": Param([1.0, 1.0, 8.0, 4.0, 4.0], "floats", "A", "integrator limits", length=5, min=0.0),
            },
            "naive": {           # sensor j -> nearest coil, A per m of sensor reading
                "kp": Param(NAIVE_KP, "floats", "A/m", "sensors 1..5", length=5, min=0.0),
                "ki": Param(NAIVE_KI, "floats", "A/(m s)", "", length=5, min=0.0),
                "kd": Param(NAIVE_KD, "floats", "A s/m", "", length=5, min=0.0),
                "z_max": Param([0.5, 2.0, 0.5, 2.0, 4.0], "floats", "A", "integrator limits", length=5, min=0.0),
            },
            "bang_bang": {
                "enabled": Param(False, "bool", "", "paper 001's hybrid: full effort beyond the threshold"),
                "threshold": Param([3e-4, 5e-3, 3e-4, 5e-3, 5e-3], "floats", "m, rad", "", length=5, gt=0.0),
                "level": Param([1.5, 1.5, 12.0, 8.0, 8.0], "floats", "A", "modal command", length=5, min=0.0),
            },
        },
        "adaptive": {
            "lambda_x": _pos(200.0, "1/s", "eq. 3.9 (paper: lambda1 = 100)"),
            "lambda_theta": _pos(200.0, "1/s", "eq. 3.9 for theta (paper: lambda2 = 80)"),
            "gp": Param([37500.0, 37500.0, 37500.0], "floats", "1/s^2", "G_P, eq. 3.13 (paper: 300 200 200)",
                        length=3, gt=0.0),
            "gd": Param([400.0, 400.0, 400.0], "floats", "1/s", "G_D (paper: 30 20 20)", length=3, gt=0.0),
            "projection": Param(0.1, "float", "", "floor of b_hat, D_B_hat as a fraction of the initial "
                                "value; 0 = the paper's unprojected laws", min=0.0, max=1.0),
            "sigma": Param(0.0, "float", "1/s", "sigma-modification leak towards the initial estimates; "
                           "0 = off", min=0.0),
            "dead_zone": Param([0.0] * 5, "floats", "m/s, rad/s", "no adaptation while |s| is below", length=5,
                               min=0.0),
            "gamma": {name: Param(value, "float", "", "adaptation gain", min=0.0)
                      for name, value in ADAPTIVE_GAMMA.items()},
            "initial": {name: Param(value, "float", "", "initial estimate (the nominal model)")
                        for name, value in ADAPTIVE_INITIAL.items()},
        },
    },
    "kinematics": {
        "sensor_as": _pos(0.070, "m", "sensor x position the pose estimate assumes (paper 001 eq. 11)"),
        "sensor_bs": _pos(0.060, "m", "sensor y position the pose estimate assumes"),
    },
    "hal": {
        "backend": Param("sim", "str", "", "I/O card backend", choices=("sim",)),
        "adc_bits": Param(16, "int", "bit", "ADC resolution", min=8, max=24),
        "adc_range_v": _pos(10.0, "V", "ADC input range is +-adc_range_v"),
        "dac_bits": Param(12, "int", "bit", "DAC resolution", min=8, max=24),
        "dac_range_v": _pos(10.0, "V", "DAC output range is +-dac_range_v"),
        "adc_names": Param(["gap1", "gap2", "gap3", "gap4", "gap5", "i_I1", "i_I2", "i_IA", "i_IC", "i_ID"],
                           "strs", "", "ADC channel names", length=10),
        "adc_zero_v": Param([1.0] * 5 + [0.0] * 5, "floats", "V",
                            "ADC volts that mean zero of the SI quantity (gap sensors: the nominal 1 mm gap)", length=10),
        "adc_scale": Param([1.0e-3] * 5 + [1.0] * 5, "floats", "SI/V",
                           "SI units per volt above adc_zero_v (gap sensors m/V, current monitors A/V)", length=10),
        "dac_names": Param(["I1", "I2", "IA", "IC", "ID"], "strs", "", "DAC channel names (amplifier inputs)", length=5),
        "card_watchdog_ms": Param(5.0, "float", "ms", "the card drives its outputs to 0 V when the loop has not "
                                  "written for this long (a stalled loop must not hold a coil at full voltage); "
                                  "0 = off", min=0.0),
    },
    "plant": {
        "carrier_mass": _pos(0.675, "kg", "Table I"),
        "carrier_size": Param([0.200, 0.270, 0.008], "floats", "m", "box x (lateral), y (travel), z", length=3, gt=0.0),
        "payload_mass": Param(0.0, "float", "kg", "point mass at the centre", min=0.0, max=5.0),
        "gravity": _pos(9.81, "m/s^2", ""),
        "magnet_size": Param([0.007, 0.025, 0.050], "floats", "m", "NdFeB magnet x, z, y", length=3, gt=0.0),
        "magnet_br": _pos(1.0, "T", "NdFeB remanence (10000 gauss)"),
        "a": _pos(0.060, "m", "eq. 2.22"),
        "b1": _pos(0.050, "m", "eq. 2.22"),
        "b2": _pos(0.070, "m", "eq. 2.22"),
        "x0": _pos(0.008, "m", "levitator wire half-spacing (Table I)"),
        "z0": _pos(0.021, "m", "levitator wire depth (Table I, printed y0)"),
        "xp": _pos(0.0065, "m", "rubber-magnet wire half-spacing (Table I)"),
        "zp": _pos(0.025, "m", "rubber-magnet wire depth (Table I, printed yp)"),
        "xs": _pos(0.0075, "m", "stabilizer wire offset (Table I)"),
        "rubber_br": _pos(0.2, "T", "rubber magnet remanence (2000 gauss)"),
        "rubber_current": Param(None, "float", "A", "null: force balance at the nominal gap", gt=0.0, nullable=True),
        "levitator_turns": _pos(110.0, "turns", "Table I"),
        "stabilizer_turns": _pos(160.0, "turns", "Table I"),
        "wire_diameter": _pos(0.5e-3, "m", "Table I"),
        "copper_resistivity": _pos(1.72e-8, "ohm m", "20 degC"),
        "track_length": _pos(0.400, "m", "paper 000 §II-B"),
        "stabilizer_coil_height": _pos(0.020, "m", "assumed: height of a stabilizer loop"),
        "coil_resistance": Param(None, "floats", "ohm", "I1 I2 IA IC ID; null: from wire length", length=5, gt=0.0, nullable=True),
        "coil_inductance": Param(None, "floats", "H", "I1 I2 IA IC ID; null: from coil geometry", length=5, gt=0.0, nullable=True),
        "amplifier_gain": _pos(5.0, "V/V", "K_A, paper 001 eq. 8-9"),
        "amplifier_clamp": _pos(9.0, "V", "input clamp, paper 001 §4"),
        "back_emf": Param(True, "bool", "", "motional EMF in the coil circuits"),
        "eddy_damping": Param(None, "float", "N s/m", "per magnet, vertical; null: thin-sheet estimate", min=0.0, nullable=True),
        "eddy_conductivity": _pos(3.5e7, "S/m", "aluminium track"),
        "eddy_wall_thickness": _pos(0.002, "m", "assumed aluminium thickness under the magnet"),
        "stop_lateral": _pos(1.0e-3, "m", "magnet clearance to the lateral stops (X range +-1 mm, paper 000 §IV-C)"),
        "stop_vertical": _pos(1.0e-3, "m", "magnet clearance to the vertical stops"),
        "stop_stiffness": _pos(2.0e5, "N/m", "contact stiffness"),
        "stop_damping": Param(100.0, "float", "N s/m", "contact damping", min=0.0),
        "sensor_as": _pos(0.070, "m", "paper 001 eq. 11 (assumed: over the outer magnets)"),
        "sensor_bs": _pos(0.060, "m", "paper 001 eq. 11 (assumed: at the magnet rows)"),
        "sensor_gain": _pos(1000.0, "V/m", "0-2 mm -> 0-2 V"),
        "sensor_gap0": _pos(1.0e-3, "m", "gap at the nominal operating point"),
        "sensor_range": _pos(2.0e-3, "m", "measuring range"),
        "sensor_bandwidth_hz": _pos(3300.0, "Hz", "paper 001 §3"),
        "sensor_noise": Param(0.5e-6, "float", "m", "rms; resolution 2 um read as +-2 sigma", min=0.0),
        "sensor_offsets": Param([0.0] * 5, "floats", "m", "calibration offsets, paper 000 Fig. 12", length=5),
        "current_monitor_gain": _pos(1.0, "V/A", ""),
        "current_monitor_noise": Param(1.0e-3, "float", "A", "rms", min=0.0),
        "floor_vibration": {
            "amplitude_x": Param(0.0, "float", "m", "", min=0.0),
            "amplitude_z": Param(0.0, "float", "m", "", min=0.0),
            "frequency_hz": _pos(0.5, "Hz", "paper 000 §IV-C"),
        },
        "initial": {name: Param(0.0, "float", "rad" if name in ("theta", "phi", "psi") else "m",
                                "initial pose", min=-0.05, max=0.05) for name in POSE},
    },
    "safety": {
        "enabled": Param(True, "bool", "", "fault detection and the safe state (0 V on every amplifier)"),
        "gap_v_min": Param(0.02, "float", "V", "a gap sensor below this is out of range or has no signal"),
        "gap_v_max": Param(1.98, "float", "V", "a gap sensor above this is out of range (2 mm = 2 V)"),
        "range_samples": Param(5, "int", "", "consecutive samples out of range that make a fault", min=1),
        "stuck_ms": _pos(10.0, "ms", "a gap sensor code unchanged this long is stuck (noise moves it ~every sample)"),
        "jump_m": _pos(50e-6, "m", "a gap reading moving more than this per sample (the carrier cannot)"),
        "jump_samples": Param(1, "int", "", "consecutive jumps that make a fault (one impossible jump is enough)", min=1),
        "travel": {name: _pos(value, "rad" if name in ("theta", "phi", "psi") else "m", "pose limit")
                   for name, value in (("X", 0.95e-3), ("theta", 15e-3), ("Z", 0.95e-3), ("phi", 12e-3),
                                       ("psi", 14e-3))},
        "travel_samples": Param(10, "int", "", "consecutive samples beyond the limits", min=1),
        "coil_threshold_a": _pos(0.05, "A", "current monitor vs RL model residual that counts"),
        "coil_fraction": Param(0.2, "float", "", "plus this fraction of the modelled current", min=0.0),
        "coil_ms": _pos(2.0, "ms", "how long the residual must persist"),
        "rearm_s": Param(0.5, "float", "s", "after a reset, range and travel are not checked this long (the "
                         "carrier lifts off its stops)", min=0.0),
    },
    "scenario": {
        "description": Param("", "str", "", "what this config demonstrates (configs/faults/*.yaml)"),
        "expect_fault": Param(None, "str", "", "the fault the scenario must raise; null: none", nullable=True),
        "within_samples": Param(0, "int", "", "after the injection, at most this many samples to the fault", min=0),
    },
    "sim": {
        "substeps": Param(2, "int", "", "RK4 steps per loop period", min=1, max=64),
        "seed": Param(0, "int", "", "noise seed", min=0),
        "events": Param([], "events", "", "scenario events: {t, kind, channel, value, duration}"),
    },
    "log": {
        "compression": Param("zstd", "str", "", "MCAP chunk compression", choices=("zstd", "lz4", "none")),
        "chunk_samples": Param(2000, "int", "", "samples per MCAP chunk", min=1, max=1000000),
        "rotate_mb": Param(0.0, "float", "MB", "daemon: start a new file past this size; 0 = never", min=0.0),
        "rotate_s": Param(0.0, "float", "s", "daemon: start a new file after this long; 0 = never", min=0.0),
    },
    "daemon": {
        "runtime_dir": Param(None, "str", "", "control socket, lock and pid file; null: $MAGLEVD_RUNTIME_DIR, "
                             "$XDG_RUNTIME_DIR/maglevd, /run/maglevd (root) or /tmp/maglevd-<uid>", nullable=True),
        "control_endpoint": Param(None, "str", "", "ZeroMQ REP endpoint; null: ipc://<runtime_dir>/control.sock",
                                  nullable=True),
        "allow_remote_control": Param(False, "bool", "", "permit a control endpoint that is not ipc or loopback"),
        "ring_seconds": Param(1.0, "float", "s", "sample ring between the loop and the logger", gt=0.0, max=60.0),
        "overrun_policy": Param("skip", "str", "", "after an overrun: skip the missed deadlines or catch up",
                                choices=("skip", "catch_up")),
        "fault_after_overruns": Param(20, "int", "", "consecutive overruns that raise a fault", min=1),
        "grace_s": Param(1.0, "float", "s", "start-up time in which overruns do not fault", min=0.0),
        "spin_us": Param(None, "float", "us", "sleep until this long before a deadline, then spin; null: 90 % "
                         "of the period, 50 % while the kernel's RT throttling is on (a SCHED_FIFO thread that "
                         "never sleeps is stopped by it for 50 ms a second)", min=0.0, nullable=True),
        "priority": Param(80, "int", "", "SCHED_FIFO priority of the loop thread; 0 = stay SCHED_OTHER",
                          min=0, max=99),
        "cpu": Param(-1, "int", "", "CPU the loop thread is pinned to; -1: the last one", min=-1),
        "lock_memory": Param(True, "bool", "", "mlockall before arming"),
        "rt_throttling": Param("disable", "str", "", "the kernel's RT throttling, which stops a busy SCHED_FIFO "
                               "loop for 50 ms a second: turn it off for the run (root; restored on exit), or "
                               "keep it (the loop then sleeps half of every period)", choices=("disable", "keep")),
    },
    "foxglove": {
        "enabled": Param(False, "bool", "", "Foxglove WebSocket server with the telemetry (foxglove-sdk)"),
        "host": Param("127.0.0.1", "str", "", "address to listen on"),
        "port": Param(8765, "int", "", "0: any free port", min=0, max=65535),
        "allow_remote": Param(False, "bool", "", "permit a host other than loopback"),
    },
    "telemetry": {
        "enabled": Param(True, "bool", "", "ZeroMQ PUB of decimated samples"),
        "endpoint": Param("tcp://127.0.0.1:9872", "str", "", "PUB endpoint (PlotJuggler's default port)"),
        "allow_remote": Param(False, "bool", "", "permit binding other than loopback or ipc"),
        "rate_hz": Param(1000.0, "float", "Hz", "decimated sample rate", gt=0.0, max=20000.0),
        "hwm": Param(100, "int", "", "send high-water mark (messages); beyond it samples are dropped", min=1),
    },
}
