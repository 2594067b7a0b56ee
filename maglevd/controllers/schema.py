"""The controllers' config section: ``controller:`` (choice, current loops, reference, PID and adaptive gains).

The design defaults come from the generated default_gains.py; the choices of
``type`` and ``partition`` from the controller table (table.py).
"""
from hal.stage_names import DOF_NAMES, dof_unit
from maglevd.config.param import Param, _pos
from maglevd.controllers.default_gains import (
                                               ADAPTIVE_INITIAL,
                                               NAIVE_KD,
                                               NAIVE_KI,
                                               NAIVE_KP,
                                               NOMINAL_L,
                                               NOMINAL_R,
                                               OBSERVER_ACCEL_PER_POSE,
                                               OBSERVER_ACCEL_PER_U,
                                               PID_KD,
                                               PID_KI,
                                               PID_KP,
                                               POSE_NOISE,
)
from maglevd.controllers.table import CONTROLLERS, choices

# tuned on configs/table2.yaml (empty and 250 g), v1 and v3 on the Monte Carlo (docs/controllers.md)
ADAPTIVE_GAMMA = {
    "a11": 1e3, "b11": 1e-4, "v1": 10.0, "a22": 10.0, "b22": 1e-5, "v2": 4.0,
    "DA_Z": 1e4, "DA_phi": 100.0, "DA_psi": 100.0, "DB_Z": 0.01, "DB_phi": 5e-4, "DB_psi": 1e-3,
    "v3": 3e5, "v4": 60.0, "v5": 60.0,
    "a31": 0.0, "a32": 0.0, "a41": 100.0, "a42": 0.0, "a43": 0.0, "a45": 0.0, "a46": 0.0, "a47": 0.0,
    "a48": 0.0, "a49": 0.0, "a51": 0.0, "a52": 0.0,
}

# the soft start's rates (m/s, rad/s; 0: a step; controllers/reference.py) where
# controller.reference_rate is null and the controller module has no REFERENCE_RATE of its
# own (registry.reference_rates); the defaults of theta, Z and phi.  A payload up to 90 %
# of the static limit is held from the Table II offsets (docs/controllers.md, Headroom)
RATE_WHERE_NULL = {"X": 0.0, "theta": 0.0, "Z": 0.0225, "phi": 0.15, "psi": 0.15}
# X's, Z's and psi's default null: the controller's own
REFERENCE_RATE = dict(RATE_WHERE_NULL, X=None, Z=None, psi=None)

SECTIONS = {
    "controller": {
        "type": Param("none", "str", "", "controller kernel", choices=choices("type")),
        "partition": Param("kinematic", "str", "", "pid: modal loops (kinematic) or sensor-nearest-coil loops "
                           "(naive), paper 001", choices=choices("partition")),
        "rates": Param("observer", "str", "", "pose rates from the velocity filter (a filtered derivative, "
                       "model-free) or the observer (steady-state Kalman filter on the modal model and the "
                       "measured coil currents, rate_observer.py)", choices=("filter", "observer")),
        "observer": {
            "bandwidth_hz": Param([150.0] * 5, "floats", "Hz", "estimator poles per DOF: the noise-versus-lag "
                                  "trade (sets the white-acceleration process noise)", length=5, gt=0.0),
            "pose": Param("estimated", "str", "", "pid: its error from the measured pose (naive: the measured "
                          "gaps), or from the observer's estimate (naive: its gaps; less noise, more lag: what a "
                          "fast design needs)",
                          choices=("measured", "estimated")),
            "load_feedforward": Param(True, "bool", "", "cancel the static load the bias estimate has learnt "
                                      "(Z, phi, psi; -d/b added to the modal command), for pid and adaptive alike.  "
                                      "With adaptive, whose v_hat learns the load too, a payload put on dips less "
                                      "but is back in its 10 % band later (docs/controllers.md, Headroom)"),
            "mass_from_load": Param(True, "bool", "", "X's model input on the carrier's mass, not the nominal "
                                    "one: the nominal mass x (1 - d_hat_Z / g) from the Z bias "
                                    "(rate_observer.load_mass_ratio; a payload "
                                    "adds mass, not inertia), and the kinematic PID's X command scaled by the same "
                                    "ratio, so its loop sees the plant it was designed on.  The ratio reads any "
                                    "static vertical load the coils carry as mass: magnets 20 % weak read as a "
                                    "heavier carrier and raise X's loop gain by up to that ratio (clamped to "
                                    "0.5-2).  From the Table II offsets with 250 g it takes the fast PID's X "
                                    "overshoot from 6.2 to 1.6 um and the fast adaptive law's from 3.2 to 1.1 um "
                                    "(1.0 and 0.6 with initial_load_std, as the fast designs set it) "
                                    "(empty: 0.6, 0.4; true pose); false: the nominal model", absent=False),
            "bias_hz": Param([40.0, 40.0, 80.0, 40.0, 40.0], "floats", "Hz", "how fast the acceleration-bias estimate (payload, "
                             "offsets, model error) follows", length=5, gt=0.0),
            "initial_load_std": Param(0.0, "float", "m/s^2", "what the filter does not know of Z's acceleration "
                                      "bias at the release, the payload (5 m/s^2 is about 0.35 kg on this "
                                      "carrier).  Z's filter starts from its steady-state covariance with this "
                                      "variance added on the bias, so its gain is the time-varying Kalman gain, "
                                      "high at first and back on the steady-state one within some 30 ms "
                                      "(rate_observer.observer_step).  From the Table II offsets with 250 g the "
                                      "bias then holds half the payload's within 1 ms (the rest of what it takes "
                                      "up there is the linear model's error at +0.45 mm), against 0.6 %; the fast "
                                      "designs set it, and their X overshoot with 250 g falls by a third to a "
                                      "half (X's mass from the load is nearer the truth while X moves).  0: the "
                                      "steady-state gain from the first sample (the default designs: there it "
                                      "slowed the adaptive law's 0.35 kg Z from 0.061 to 0.086 s)",
                                      min=0.0, absent=0.0),
            "accel_per_pose": Param(OBSERVER_ACCEL_PER_POSE, "floats", "1/s^2", "model a = k/m per DOF "
                                    "(design_gains.py)", length=5),
            "accel_per_u": Param(OBSERVER_ACCEL_PER_U, "floats", "per modal A", "model b = g/m per DOF "
                                 "(design_gains.py)", length=5),
            "pose_noise": Param(POSE_NOISE, "floats", "m, rad", "rms pose noise per sample (sensor noise "
                                "through the geometry)", length=5, gt=0.0),
        },
        "allocation": {
            "enabled": Param(True, "bool", "", "when a coil reaches its limit, the others of its block take over "
                             "what they can of the modal command, by priority (allocation.py); false: clip each "
                             "coil alone"),
            "weights": Param([10.0, 1.0, 100.0, 100.0, 100.0], "floats", "", "priority of X theta Z phi psi "
                             "within each block (lateral X theta, vertical Z phi psi)", length=5, gt=0.0),
        },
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
        "reference": {name: Param(0.0, "float", dof_unit(name), "reference pose", min=-2e-3, max=2e-3)
                      for name in DOF_NAMES},
        "reference_rate": {name: Param(REFERENCE_RATE[name], "float", dof_unit(name) + "/s", "the reference "
                                       "follows a change of controller.reference at most this fast, and on a DOF "
                                       "with a rate starts from the measured pose (a soft start); 0 = a step; "
                                       "null = the controller's own (X: the kinematic PID 0.03 m/s, its X "
                                       "integrator held while the reference moves, the others a step; Z: the "
                                       "adaptive law 0.016 m/s, the kinematic PID 0.017, the others 0.0225; psi: "
                                       "the adaptive law 0.18 rad/s, the kinematic PID 0.12, the others 0.15; "
                                       "a log records the null, so its replay takes the code's value then: pin "
                                       "the rate where a log must replay across versions)",
                                       min=0.0, nullable=True, absent=0.0)
                           for name in DOF_NAMES},
        "reference_coordinated": Param(False, "bool", "", "a move's ramps all end together, in the slowest "
                                       "DOF's time (each magnet travels a straight line; controllers/reference.py); "
                                       "false: each DOF at its own reference_rate.  Off by default: all DOFs "
                                       "then stop at once, which from the Table II offsets with a payload "
                                       "saturates IA (Monte Carlo 82 % against 94 %, docs/controllers.md)"),
        "reference_acceleration": {name: Param(None, "float", "", "the fraction of each of this DOF's ramps spent "
                                               "accelerating from rest at its start (0: the ramp starts at full "
                                               "speed, and its rate error kicks the coils at the release; its sum "
                                               "with reference_deceleration at most 1; coordinated moves are "
                                               "straight lines only with equal shares); null = the controller's "
                                               "own (Z: the kinematic PID 0.2, which feeds the reference's rate "
                                               "forward; everything else 0; a log records the null, so its replay "
                                               "takes the code's value then: pin it where a log must replay across "
                                               "versions)", min=0.0, max=1.0, nullable=True,
                                               absent=0.0)
                                   for name in DOF_NAMES},
        "reference_deceleration": Param(0.6, "float", "", "the fraction of each ramp's time spent decelerating "
                                        "to rest at its end (0: the ramp ends at full speed, and the coils must "
                                        "stop the carrier at once)", min=0.0, max=1.0, absent=0.0),
        "excitation": {
            "dof": Param("none", "str", "", "DOF the reference excitation is added to", choices=("none",) + DOF_NAMES),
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
                "integration_band": Param([1e-4, 5e-4, 0.0, 3e-4, 5e-5], "floats", "m, rad", "integral separation: "
                                          "the integrator runs only while |error| is within this (0 = always); "
                                          "from the Table II offsets it takes theta's overshoot from 0.59 to "
                                          "0.07 mrad, phi's from 0.20 to 0.07, psi's from 0.091 to 0.009 (true "
                                          "pose; 50 urad is 8x psi's noise at rest, and the load feedforward "
                                          "carries a static moment, so the integrator still engages).  Z keeps "
                                          "its: it carries the payload",
                                          length=5, min=0.0),
                "hold_while_moving": Param([1.0, 0.0, 0.0, 1.0, 0.0], "floats", "", "per DOF, 1: no "
                                           "integration while its reference ramps (controllers/reference.py): "
                                           "the lag behind a ramp, integrated, is an overshoot at its end.  X "
                                           "and phi: Z and psi carry a payload's load and moment during the move "
                                           "(Monte Carlo, docs/controllers.md)", length=5, min=0.0, max=1.0,
                                           absent=[0.0] * 5),
                "rate_feedforward": Param([0.0, 0.0, 1.0, 0.0, 0.0], "floats", "", "per DOF, the share of the "
                                          "reference's rate along a move in the D term, kd (f dref/dt - rate) "
                                          "(0: kd damps the measured rate alone, and the carrier lags a ramp).  Z "
                                          "then follows its ramp, so from the Table II offsets it settles as the "
                                          "ramp ends (docs/controllers.md, Monte Carlo); a step or an excitation "
                                          "has no rate to feed", length=5, min=0.0, max=1.0, absent=[0.0] * 5),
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
            "gp": Param([60000.0, 37500.0, 37500.0], "floats", "1/s^2", "G_P, eq. 3.13, Z phi psi (paper: 300 "
                        "200 200); Z's the stiffer, as it carries the load (Monte Carlo: docs/controllers.md)",
                        length=3, gt=0.0),
            "gd": Param([500.0, 400.0, 400.0], "floats", "1/s", "G_D (paper: 30 20 20)", length=3, gt=0.0),
            "projection": Param(0.1, "float", "", "floor of b_hat, D_B_hat as a fraction of the initial "
                                "value; 0 = the paper's unprojected laws", min=0.0, max=1.0),
            "sigma": Param(0.0, "float", "1/s", "sigma-modification leak towards the initial estimates; "
                           "0 = off", min=0.0),
            "dead_zone": Param([0.0] * 5, "floats", "m/s, rad/s", "no adaptation while |s| is below", length=5,
                               min=0.0),
            "hold_when_saturated": Param(True, "bool", "", "no adaptation on a DOF whose last command the "
                                         "coils could not deliver (a coil at its limit) where it would push the "
                                         "command further that way: the anti-windup of the estimates "
                                         "(adaptive_law.py).  From the Table II offsets with 0.35 kg it takes psi's "
                                         "settling from 0.19 to 0.07 s; false: the paper's law", absent=False),
            "mass_from_load": Param(True, "bool", "", "X's b_hat (the carrier's mass) scaled by the mass the "
                                    "static load on Z implies, 1 - d_hat_Z / g from the observer's bias (with "
                                    "controller.rates: observer; adaptive.mass_ratio).  From the Table II offsets "
                                    "with 250 g it takes X's overshoot from 0.0078 to 0.0029 mm (empty: 0.0022; "
                                    "observer.mass_from_load on); "
                                    "false: the paper's law", absent=False),
            "estimated_pose": Param(False, "bool", "", "the law works on the observer's pose (its errors and its "
                                    "model terms) instead of the measured one, with controller.rates: observer.  "
                                    "Less noise, more lag: what configs/adaptive_fast.yaml needs"),
            "load_gain_start": Param(3.0, "float", "", "gamma.v3 (Z's load estimate) at the controller's first "
                                     "sample, as a multiple of gamma.v3, relaxing to it with load_gain_tau_s: "
                                     "the payload learnt fast after the release, the loop at gamma.v3's margins "
                                     "at rest.  With 250 g from the Table II offsets Z's overshoot stays within "
                                     "1.2x empty (at 1: 2.1-2.9x at the law's 0.016 m/s Z ramp); 1 = off",
                                     min=1.0, absent=1.0),
            "load_gain_tau_s": Param(0.1, "float", "s", "time constant of load_gain_start's relaxation", gt=0.0,
                                     absent=0.1),
            "gamma": {name: Param(value, "float", "", "adaptation gain", min=0.0)
                      for name, value in ADAPTIVE_GAMMA.items()},
            "initial": {name: Param(value, "float", "", "initial estimate (the nominal model)")
                        for name, value in ADAPTIVE_INITIAL.items()},
        },
    },
}


def _ramp_shares(config):
    """Each controller's ramp shares (a live switch can run any of them, each on its
    own where the config's share is null) within the ramp's time."""
    from maglevd.controllers.registry import reference_accelerations     # registry imports this module
    c = config["controller"]
    for entry in CONTROLLERS:
        for name, accel in zip(DOF_NAMES, reference_accelerations(config, entry=entry)):
            if accel + c["reference_deceleration"] > 1.0:
                given = accel if c["reference_acceleration"][name] is not None else \
                    f"null: the {entry.name} controller's own {accel}"
                return (f"controller.reference_acceleration.{name} ({given}) + controller.reference_deceleration "
                        f"({c['reference_deceleration']}) exceed 1: a ramp cannot spend more than its whole time "
                        "speeding up and slowing down")
    return None


# checks across keys, each config -> a message naming the keys, or None (config/loader.check_relations)
RELATIONS = (_ramp_shares,)
