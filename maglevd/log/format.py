"""The maglevd MCAP log format (README "Log format").

/maglev/sample  protobuf maglevd.Sample, one per loop sample:
                t (s), seq, adc[n_adc] codes, dac[n_dac] codes, measured pose
                X theta Z phi psi (m, rad; deviations from the operating point),
                measured coil currents i[5] (A)
/sim/truth      protobuf maglevd.SimTruth (sim backend only), every sample:
                true pose, its rates (X_dot ...), true coil currents i[5]
/maglev/controller/<type>  protobuf, the controller's state after each sample
                (fields named by its STATE layout: reference, pose rates,
                modal command u, current commands, integrators, estimates ...)
/maglev/timing  protobuf maglevd.Timing (real-time loop only): t, lateness_us, exec_us
/maglev/event   json with a jsonschema: {t, kind, detail}
Metadata "maglevd.config" holds the effective config as YAML, "maglevd.derived"
the derived plant parameters; the config is also attached as config.yaml.
"""
import numpy as np

from maglevd.log.proto_layout import Field, FixedProtoMessage
from sim_plant.layout import DOF_NAMES

FORMAT_VERSION = "1"

EVENT_SCHEMA = {
    "type": "object",
    "title": "maglevd.Event",
    "properties": {
        "t": {"type": "number", "description": "s"},
        "kind": {"type": "string", "description": "start, stop, config, scenario, fault, ..."},
        "detail": {"type": "string"},
    },
    "required": ["t", "kind", "detail"],
}


def sample_message(n_adc, n_dac):
    return FixedProtoMessage("maglevd.Sample", (
        Field("t", "double"), Field("seq", "fixed64"),
        Field("adc", "sfixed32[]", n_adc), Field("dac", "sfixed32[]", n_dac),
        *(Field(name, "double") for name in DOF_NAMES),
        Field("i", "double[]", 5)))


TRUTH_MESSAGE = FixedProtoMessage("maglevd.SimTruth", (
    Field("t", "double"),
    *(Field(name, "double") for name in DOF_NAMES),
    *(Field(name + "_dot", "double") for name in DOF_NAMES),
    Field("i", "double[]", 5), Field("card_watchdog_trips", "double")))


TIMING_MESSAGE = FixedProtoMessage("maglevd.Timing", (
    Field("t", "double"), Field("lateness_us", "double"), Field("exec_us", "double")))


def timing_columns(rows, layout):
    timing = rows[:, layout.timing]
    return {"t": rows[:, 0], "lateness_us": timing[:, 0] * 1e-3, "exec_us": timing[:, 1] * 1e-3}


def sample_columns(rows, layout):
    """/maglev/sample columns from loop rows (maglevd.rt.sample_row)."""
    pose = rows[:, layout.pose]
    cols = {"t": rows[:, 0], "seq": rows[:, 1].astype(np.uint64),
            "adc": rows[:, layout.adc].astype(np.int32), "dac": rows[:, layout.dac].astype(np.int32),
            "i": rows[:, layout.i]}
    for k, name in enumerate(DOF_NAMES):
        cols[name] = pose[:, k]
    return cols


def truth_columns(rows, layout):
    """/sim/truth columns from the sim card's aux values (sim_plant.stage.truth)."""
    aux = rows[:, layout.aux]
    cols = {"t": rows[:, 0], "i": aux[:, 10:15], "card_watchdog_trips": aux[:, 15]}
    for k, name in enumerate(DOF_NAMES):
        cols[name] = aux[:, k]
        cols[name + "_dot"] = aux[:, 5 + k]
    return cols


def log_time_ns(t):
    """Sample times (s) as MCAP log times (integer ns)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def controller_topic(module_name):
    return "/maglev/controller/" + module_name


def controller_message(module_name, state_layout):
    """A message with one field per state field, t first."""
    words = module_name.split("_")
    name = "maglevd." + "".join(w.capitalize() for w in words) + "State"
    fields = [Field("t", "double")]
    for field, count in state_layout.fields:
        fields.append(Field(field, "double") if count == 1 else Field(field, "double[]", count))
    return FixedProtoMessage(name, tuple(fields))


def controller_columns(rows, layout, state_layout, offset=0):
    """Columns of a controller whose state starts at `offset` within the row's ctrl block."""
    ctrl = rows[:, layout.ctrl][:, offset:offset + state_layout.size]
    cols = {"t": rows[:, 0]}
    for field, count in state_layout.fields:
        sl = state_layout.slice(field)
        cols[field] = ctrl[:, sl.start] if count == 1 else ctrl[:, sl]
    return cols
