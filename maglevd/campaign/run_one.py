"""One campaign run in the worker: the simulated stage in lockstep (the kernels of
`maglevd sim`), then its metrics as one flat row (`maglevd report`'s own
functions: maglevd.tools.report.transient_and_effort).  No MCAP is written."""
import time

import numpy as np

from hal.backends import make_card
from maglevd.controllers.layout import COMMON_STATE
from maglevd.rt.wiring import make_loop
from maglevd.safety import faults
from maglevd.tools.report import coil_resistances, transient_and_effort

STEADY_FRACTION = 0.25          # as maglevd report: the last quarter of the run is "at rest"
S_REF = COMMON_STATE.offset("ref")


def simulate(config, duration_s, reuse=False):
    """(rows, loop) of a lockstep run: every sample row in memory.  reuse: write
    into this process's one reused buffer (valid until the next reuse call), so a
    campaign does not page-fault a fresh ~9 MB array in for every run."""
    rate = config["loop"]["rate_hz"]
    n = int(round(duration_s * rate))
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    rows = _reused_rows(n, loop.layout.width) if reuse else np.zeros((n, loop.layout.width))
    loop.entry.run_lockstep(card.device, loop.io, loop.ctrl, loop.safety, loop.buf, rate, 0, rows)
    return rows, loop


_rows_buffer = np.zeros(0)


def _reused_rows(n, width):
    """n x width rows out of one buffer kept for the process (grown when needed);
    every row is overwritten by the run."""
    global _rows_buffer
    if _rows_buffer.size < n * width:
        _rows_buffer = np.zeros(n * width)
    return _rows_buffer[:n * width].reshape(n, width)


def reference_columns(rows, loop, config):
    """[n, 5] reference per sample: the controller's state where it logs one, else
    NaN (transient_and_effort reads that as controller.reference, as the report
    does a log without controller state)."""
    if loop.logged:
        off = loop.logged[0].offset
        return rows[:, loop.layout.ctrl][:, off + S_REF:off + S_REF + 5]
    return np.full((rows.shape[0], 5), np.nan)


def flatten(report):
    """'<metric>.<DOF or coil>' columns from the report's dof and coils tables."""
    return {f"{metric}.{name}": float(v) for group in ("dof", "coils") for name, values in report[group].items()
            for metric, v in values.items()}


def metrics_row(rows, loop, config):
    """The run's metrics, flattened: '<metric>.<DOF or coil>', fault, fault_sample."""
    rate = config["loop"]["rate_hz"]
    t = rows[:, 0]
    steady = slice(int(len(t) * (1 - STEADY_FRACTION)), len(t))
    lay = loop.layout
    out = transient_and_effort(t, rows[:, lay.pose], reference_columns(rows, loop, config), rows[:, lay.i],
                               rows[:, lay.dac], config, rate, steady,
                               coil_resistances(getattr(loop.card, "derived", None)))
    row = flatten(out)
    fault = faults.describe(loop.safety[1])
    row["fault"] = fault["cause"] if fault else "none"
    row["fault_sample"] = fault["sample"] if fault else -1
    return row


def run_config(config, duration_s):
    """Simulate and measure; a config the stage cannot be built from is a row with
    `invalid` set, never an exception."""
    t0 = time.perf_counter()
    try:
        rows, loop = simulate(config, duration_s, reuse=True)
    except (ValueError, ArithmeticError) as e:
        return {"invalid": f"the simulated stage: {e}", "wall_s": time.perf_counter() - t0}
    row = metrics_row(rows, loop, config)
    row["invalid"] = ""
    row["samples"] = int(rows.shape[0])
    row["wall_s"] = time.perf_counter() - t0
    return row


def metrics_from_log(path):
    """The same row from a run's MCAP (`maglevd campaign rerun`): `maglevd report`'s
    analysis of the file, flattened as metrics_row does."""
    from maglevd.tools.report import analyse
    rep = analyse(path)
    row = flatten(rep)
    fault = next((e["detail"] for e in rep["events"] if e["kind"] == "fault"), None)
    row["fault"] = fault["cause"] if fault else "none"
    row["fault_sample"] = fault["sample"] if fault else -1
    return row
