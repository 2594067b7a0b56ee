"""The maglevd MCAP log format (README "Log format").

/maglev/sample  protobuf maglevd.Sample, one per loop sample:
                t (s), seq, adc[n_adc] codes, dac[n_dac] codes, measured pose
                X theta Z phi psi (m, rad; deviations from the operating point),
                measured coil currents i[5] (A)
<aux topic>     the card's own aux values, every sample, as the card declares
                them (hal.card.aux_*); the sim card: /sim/truth, protobuf
                maglevd.SimTruth: true pose, its rates (X_dot ...), true coil
                currents i[5], card_watchdog_trips; other cards: none
/maglev/controller/<type>  protobuf, the controller's state after each sample
                (fields named by its STATE layout: reference, pose rates,
                modal command u, current commands, integrators, estimates ...)
/maglev/timing  protobuf maglevd.Timing (real-time loop only): t, lateness_us, exec_us
/maglev/event   json with a jsonschema: {t, kind, detail}
Metadata "maglevd.config" holds the effective config as YAML, "maglevd.derived"
the derived plant parameters; the config is also attached as config.yaml.
"""
import numpy as np

from hal.stage_names import DOF_NAMES
from maglevd.log.proto_layout import Field, FixedProtoMessage
from maglevd.rt.array_layout import ArrayLayout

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


def aux_message(card):
    """The message a card's aux values are logged as (hal.card: aux_message, aux_fields), t first."""
    return fields_message(card.aux_message, card.aux_fields)


def aux_columns(rows, layout, card):
    """Columns of the card's aux values (the sim card's: sim_plant.stage.truth) from loop rows."""
    return _block_columns(rows, rows[:, layout.aux], ArrayLayout(card.aux_fields))


def log_time_ns(t):
    """Sample times (s) as MCAP log times (integer ns)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def controller_topic(module_name):
    return "/maglev/controller/" + module_name


def fields_message(full_name, fields):
    """A fixed-layout message with t, then one double (or double[count]) per (name, count)."""
    out = [Field("t", "double")]
    for field, count in fields:
        out.append(Field(field, "double") if count == 1 else Field(field, "double[]", count))
    return FixedProtoMessage(full_name, tuple(out))


def controller_message(module_name, state_layout):
    """A message with one field per state field, t first."""
    words = module_name.split("_")
    return fields_message("maglevd." + "".join(w.capitalize() for w in words) + "State", state_layout.fields)


def _block_columns(rows, block, fields):
    cols = {"t": rows[:, 0]}
    for field, count in fields.fields:
        sl = fields.slice(field)
        cols[field] = block[:, sl.start] if count == 1 else block[:, sl]
    return cols


def controller_columns(rows, layout, state_layout, offset=0):
    """Columns of a controller whose state starts at `offset` within the row's ctrl block."""
    return _block_columns(rows, rows[:, layout.ctrl][:, offset:offset + state_layout.size], state_layout)
