"""The simulator's config sections: ``plant:`` (the stage's physics), ``scenario:`` and ``sim:`` (steps, seed, events).

Where a plant value is derived when left null, the derivation is in build.py.
"""
from hal.stage_names import DOF_NAMES, dof_unit
from maglevd.config.param import Param, _pos

SECTIONS = {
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
        "initial": {name: Param(0.0, "float", dof_unit(name), "initial pose", min=-0.05, max=0.05)
                    for name in DOF_NAMES},
    },
    "scenario": {
        "description": Param("", "str", "", "what this config demonstrates (configs/faults/*.yaml)"),
        "expect_fault": Param(None, "str", "", "the fault the scenario must raise; null: none", nullable=True),
        "within_samples": Param(0, "int", "", "after the injection, at most this many samples to the fault", min=0),
    },
    "sim": {
        "substeps": Param(1, "int", "", "RK4 steps per loop period", min=1, max=64),
        "magnetics": Param("per_step", "str", "", "per_stage: the magnetic forces at every RK4 stage; per_step: "
                           "once per step, held over its stages (faster; accuracy in scripts/bench_campaign.py)",
                           choices=("per_stage", "per_step")),
        "seed": Param(0, "int", "", "noise seed", min=0, max=2**64 - 1),
        "events": Param([], "events", "", "scenario events: {t, kind, channel, value, duration}"),
    },
}
