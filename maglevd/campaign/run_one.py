"""One campaign run in the worker: the simulated stage in lockstep (the kernels of
`maglevd sim`), then its metrics as one flat row (`maglevd report`'s own
functions: maglevd.tools.report.transient_and_effort).  No MCAP is written."""
import threading
import time

import numpy as np

from hal.backends import make_card
from maglevd.controllers.layout import COMMON_STATE
from maglevd.rt.wiring import make_loop
from maglevd.safety import faults
from maglevd.tools.report import coil_resistances, transient_and_effort

STEADY_FRACTION = 0.25          # as maglevd report: the last quarter of the run is "at rest"
S_REF = COMMON_STATE.offset("ref")

# the columns the figures read, in this order: t, pose (5), reference (5), coil currents (5), DAC codes (5)
C_T, C_POSE, C_REF, C_I, C_DAC = 0, slice(1, 6), slice(6, 11), slice(11, 16), slice(16, 21)
N_FIGURE_COLUMNS = 21
CHUNK_SAMPLES = 500          # 430 kB of rows: the cycle writes them within the core's L2 cache


def _make(config):
    card = make_card(config)
    card.open()
    return make_loop(config, card)


def simulate(config, duration_s, reuse=False):
    """(rows, loop) of a lockstep run: every sample row in memory.  reuse: write
    into this thread's one reused buffer (valid until this thread's next reuse
    call), so a campaign does not page-fault a fresh ~9 MB array in for every run."""
    rate = config["loop"]["rate_hz"]
    n = int(round(duration_s * rate))
    loop = _make(config)
    rows = _reused("rows", n, loop.layout.width) if reuse else np.zeros((n, loop.layout.width))
    loop.entry.run_lockstep(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, rate, 0, rows)
    return rows, loop


def simulate_figure_columns(config, duration_s, reuse=False):
    """(columns, loop) of a lockstep run that keeps only what the figures read
    (figure_columns).  The cycle runs CHUNK_SAMPLES rows at a time into one small
    buffer, gathered after each chunk, all in one compiled call
    (run_lockstep_columns): the same samples as simulate (every sample's seq and
    time are the same), but ~9 MB of rows are never written out of the cache and
    read back (measured: the loop 4 % faster, the figures 3x), and no Python runs
    between chunks (a NumPy gather a chunk cost 18 us, 20 of them 3 % of a run).
    reuse: the chunk and the columns in this thread's reused buffers (valid until
    its next reuse call; without it both are fresh): no fresh 1.7 MB array a
    run, which the allocator may hand back to the kernel and fault in again
    (under Dask's MALLOC_TRIM_THRESHOLD_ it did, every run: docs/campaign_speed.md)."""
    rate = config["loop"]["rate_hz"]
    n = int(round(duration_s * rate))
    loop = _make(config)
    m = max(min(n, CHUNK_SAMPLES), 1)
    chunk = _reused("chunk", m, loop.layout.width) if reuse else np.zeros((m, loop.layout.width))
    # column-major: each figure reads its columns as contiguous streams (the figures 0.59-0.65 -> 0.49-0.50 ms a run)
    cols = _reused("columns", n, N_FIGURE_COLUMNS, column_major=True) if reuse else \
        np.empty((n, N_FIGURE_COLUMNS), order="F")
    index = _figure_column_index(loop)
    if index.shape[0] != cols.shape[1] or index.max() >= chunk.shape[1]:    # the kernel has no bounds checks
        raise ValueError(f"simulate_figure_columns: column index {index.tolist()} does not fit rows of "
                         f"{chunk.shape[1]} into {cols.shape[1]} columns")
    loop.entry.run_lockstep_columns(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, rate, chunk,
                                    index, cols)
    return cols, loop


_buffers = threading.local()      # per thread: a worker's warm-up runs on its event loop's thread


def _reused(name, n, width, column_major=False):
    """n x width out of this thread's one buffer of that name (grown when needed),
    row-major or column-major; the caller overwrites what it reads."""
    buf = getattr(_buffers, name, None)
    if buf is None or buf.size < n * width:
        buf = np.zeros(n * width)
        setattr(_buffers, name, buf)
    return buf[:n * width].reshape(width, n).T if column_major else buf[:n * width].reshape(n, width)


def _figure_column_index(loop):
    """The row columns of t, pose, reference, coil currents and DAC codes; the
    reference's are -1 where no controller state is logged."""
    lay = loop.layout
    if loop.logged:
        first = lay.ctrl.start + loop.logged[0].offset + S_REF
        ref = list(range(first, first + 5))
    else:
        ref = [-1] * 5
    return np.array([0] + list(range(lay.pose.start, lay.pose.stop)) + ref + list(range(lay.i.start, lay.i.stop))
                    + list(range(lay.dac.start, lay.dac.stop)))


def figure_columns(rows, loop):
    """[n, N_FIGURE_COLUMNS] what the figures read, from a run's rows: the
    reference NaN where no controller logged one (transient_and_effort reads that
    as controller.reference, as the report does a log without controller state)."""
    index = _figure_column_index(loop)
    cols = rows[:, np.maximum(index, 0)]
    cols[:, index < 0] = np.nan
    return cols


def flatten(report):
    """'<metric>.<DOF or coil>' columns from the report's dof and coils tables."""
    return {f"{metric}.{name}": float(v) for group in ("dof", "coils") for name, values in report[group].items()
            for metric, v in values.items()}


def metrics_row(rows, loop, config):
    """The run's metrics from its rows, flattened: '<metric>.<DOF or coil>', fault, fault_sample."""
    return figures_row(figure_columns(rows, loop), loop, config)


def figures_row(cols, loop, config):
    """The same from its figure columns (simulate_figure_columns)."""
    n = cols.shape[0]
    steady = slice(int(n * (1 - STEADY_FRACTION)), n)
    out = transient_and_effort(cols[:, C_T], cols[:, C_POSE], cols[:, C_REF], cols[:, C_I], cols[:, C_DAC], config,
                               config["loop"]["rate_hz"], steady,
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
        cols, loop = simulate_figure_columns(config, duration_s, reuse=True)
    except (ValueError, ArithmeticError) as e:
        return {"invalid": f"the simulated stage: {e}", "wall_s": time.perf_counter() - t0}
    row = figures_row(cols, loop, config)
    row["invalid"] = ""
    row["samples"] = int(cols.shape[0])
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
