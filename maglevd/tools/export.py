"""Export a maglevd log as one flat table (CSV or Parquet), one row per sample.

Columns, in order:
    t, seq, adc_0..adc_<n_adc-1>, dac_0..dac_<n_dac-1>, X, theta, Z, phi, psi, i_0..i_4
    truth_X .. truth_psi, truth_X_dot .. truth_psi_dot, truth_i_0..truth_i_4   (when /sim/truth exists)
    lateness_us, exec_us                                                      (when /maglev/timing exists)

The topics are joined on row order: each is one message per loop sample, and
their t columns must match exactly (checked; a mismatch is refused).

CSV: a header line, then integers as integers and floats as "%.17g", so every
value reads back bit-exact (float(text) == the logged double).  Parquet: via
pyarrow (imported only when asked for), int columns kept as int32/uint64.

The table is written in blocks of rows, and to a temporary file in the output's
directory that replaces the output only once complete: a failed export never
leaves a partial file.
"""
import os
import secrets

import numpy as np

from hal.stage_names import DOF_NAMES
from maglevd.log.format import TIMING_MESSAGE
from maglevd.log.reader import Log, LogError
from maglevd.tools.output_path import check_output_path

FORMATS = ("csv", "parquet")
BLOCK_ROWS = 50_000
TIMING_TOPIC = "/maglev/timing"


def timing_columns(log):
    """/maglev/timing columns of an open Log, or None when the log has no timing (lockstep runs).

    Log.messages lists no layout for /maglev/timing, so Log.columns would refuse the
    topic; the layout it is written with (maglevd.log.format.TIMING_MESSAGE) is
    supplied here, and Log.columns still checks the channel's schema name against it."""
    if not log.has(TIMING_TOPIC):
        return None
    log.messages.setdefault(TIMING_TOPIC, TIMING_MESSAGE)
    return log.columns(TIMING_TOPIC)


def atomic_output(out):
    """(file object, temp path) of a temporary file beside `out` (os.replace it when done)."""
    out = os.path.abspath(os.fspath(out))
    while True:     # as tempfile.mkstemp, but with the umask's permissions (mkstemp makes 0600)
        tmp = os.path.join(os.path.dirname(out), f".{os.path.basename(out)}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        return os.fdopen(fd, "wb"), tmp


def _flat_columns(log):
    """[(name, 1-D array)] of the joined table; the arrays are views of Log.columns."""
    sample = log.columns("/maglev/sample")
    n = len(sample["t"])
    cols = [("t", sample["t"]), ("seq", sample["seq"])]
    for field in ("adc", "dac"):
        a = sample[field]
        cols += [(f"{field}_{k}", a[:, k]) for k in range(a.shape[1])]
    cols += [(name, sample[name]) for name in DOF_NAMES]
    cols += [(f"i_{k}", sample["i"][:, k]) for k in range(sample["i"].shape[1])]

    def joined(topic, cols_of_topic):
        t = cols_of_topic["t"]
        if len(t) != n:
            raise LogError(f"{log.path}: {topic} has {len(t)} messages but /maglev/sample has {n}; "
                           "cannot join them row by row")
        if not np.array_equal(t, sample["t"]):
            k = int(np.flatnonzero(t != sample["t"])[0])
            raise LogError(f"{log.path}: {topic} row {k} is at t={t[k]!r} but /maglev/sample row {k} "
                           f"at t={sample['t'][k]!r}; cannot join them row by row")
        return cols_of_topic

    if log.has("/sim/truth"):
        truth = joined("/sim/truth", log.columns("/sim/truth"))
        cols += [(f"truth_{name}", truth[name]) for name in DOF_NAMES]
        cols += [(f"truth_{name}_dot", truth[name + "_dot"]) for name in DOF_NAMES]
        cols += [(f"truth_i_{k}", truth["i"][:, k]) for k in range(truth["i"].shape[1])]
    timing = timing_columns(log)
    if timing is not None:
        timing = joined(TIMING_TOPIC, timing)
        cols += [("lateness_us", timing["lateness_us"]), ("exec_us", timing["exec_us"])]
    return n, cols


def _write_csv(f, n, cols, block_rows):
    names = [name for name, _ in cols]
    row_fmt = ",".join("%d" if np.issubdtype(a.dtype, np.integer) else "%.17g" for _, a in cols) + "\n"
    f.write((",".join(names) + "\n").encode())
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        # tolist: Python ints stay ints (uint64 seq exact), floats are the logged doubles
        rows = zip(*(a[start:stop].tolist() for _, a in cols))
        f.write("".join([row_fmt % row for row in rows]).encode())


def _write_parquet(f, n, cols, block_rows):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("parquet export needs pyarrow, which is not installed: pip install pyarrow") from None
    schema = pa.schema([(name, pa.from_numpy_dtype(a.dtype)) for name, a in cols])
    with pq.ParquetWriter(f, schema, compression="zstd") as writer:
        for start in range(0, max(n, 1), block_rows):
            stop = min(start + block_rows, n)
            writer.write_table(pa.table([pa.array(np.ascontiguousarray(a[start:stop])) for _, a in cols],
                                        schema=schema))


def export_log(path, out, fmt, block_rows=BLOCK_ROWS):
    """Write the log at `path` as a flat table to `out`; fmt "csv" or "parquet".

    Returns {"rows": n, "columns": [names], "path": out}.  Raises LogError for a log
    that cannot be read, ValueError for a bad format or output path (and RuntimeError
    when parquet is asked for without pyarrow); nothing is left at `out` on failure."""
    if fmt not in FORMATS:
        raise ValueError(f"export format {fmt!r}: must be one of {', '.join(FORMATS)}")
    check_output_path(out, path)
    with Log(path) as log:
        n, cols = _flat_columns(log)
        f, tmp = atomic_output(out)
        try:
            with f:
                (_write_csv if fmt == "csv" else _write_parquet)(f, n, cols, block_rows)
            os.replace(tmp, out)
        except BaseException:
            os.unlink(tmp)
            raise
    return {"rows": int(n), "columns": [name for name, _ in cols], "path": os.fspath(out)}
