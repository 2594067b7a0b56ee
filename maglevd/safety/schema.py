"""The safety monitor's config section: ``safety:`` (fault checks, their thresholds, the re-arm time)."""
from hal.stage_names import DOF_NAMES, dof_unit
from maglevd.config.param import Param, _pos

_TRAVEL = (0.95e-3, 15e-3, 0.95e-3, 12e-3, 14e-3)     # X theta Z phi psi

SECTIONS = {
    "safety": {
        "enabled": Param(True, "bool", "", "fault detection and the safe state (0 V on every amplifier)"),
        "gap_v_min": Param(0.02, "float", "V", "a gap sensor below this is out of range or has no signal"),
        "gap_v_max": Param(1.98, "float", "V", "a gap sensor above this is out of range (2 mm = 2 V)"),
        "range_samples": Param(5, "int", "", "consecutive samples out of range that make a fault", min=1),
        "stuck_ms": _pos(10.0, "ms", "a gap sensor code unchanged this long is stuck (noise moves it ~every sample)"),
        "jump_m": _pos(50e-6, "m", "a gap reading moving more than this per sample (the carrier cannot)"),
        "jump_samples": Param(1, "int", "", "consecutive jumps that make a fault (one impossible jump is enough)", min=1),
        "travel": {name: _pos(value, dof_unit(name), "pose limit") for name, value in zip(DOF_NAMES, _TRAVEL)},
        "travel_samples": Param(10, "int", "", "consecutive samples beyond the limits", min=1),
        "coil_threshold_a": _pos(0.05, "A", "current monitor vs RL model residual that counts"),
        "coil_fraction": Param(0.5, "float", "", "plus this fraction of the larger of the modelled and "
                               "the measured current: a coil whose R and L are 20 % off the model's carries that "
                               "much more or less in a fast transient, and lags through the model's zero crossings "
                               "(0.35 tripped 2 of 500 Monte Carlo runs; the modelled current alone, 1 of 500: "
                               "docs/controllers.md, Monte Carlo); an open coil still leaves the whole modelled "
                               "current, an amplifier stuck at the clamp the whole measured one", min=0.0),
        "coil_ms": _pos(2.0, "ms", "how long the residual must persist"),
        "rearm_s": Param(0.5, "float", "s", "after a reset, range, stuck and travel are not checked this long "
                         "(the carrier lifts off its stops)", min=0.0),
        "auto_reset": {
            "enabled": Param(False, "bool", "", "re-arm by itself after a transient cause (an overrun burst from "
                             "a host stall); sensor and coil faults always wait for `maglevd reset`"),
            "max_resets": Param(3, "int", "", "at most this many automatic resets ...", min=1),
            "window_s": _pos(600.0, "s", "... within this long"),
            "holdoff_s": _pos(1.0, "s", "after the fault latched"),
        },
        "park_after_fault": Param(True, "bool", "", "after an overrun burst or a travel fault (readings still "
                                  "trusted) steer the carrier onto its -X stop before 0 V (maglevd.safety.park)"),
        "park_speed": Param(1.5e-3, "float", "m/s", "the contact speed of a park (after a fault, and on `maglevd "
                            "stop`)", gt=0.0, max=2e-3),
        "park_max_s": _pos(3.0, "s", "a park that has not landed by then ends at 0 V"),
        "stop_lateral_m": _pos(1.0e-3, "m", "the stage's lateral clearance to its stops: a lateral sensor within "
                               "0.1 mm of it while the vertical sensors are live is resting on a stop, not dead"),
    },
}
