"""Export a maglevd log as one flat table (CSV or Parquet), one row per sample.

Columns, in order, each named <name>_<unit> (SI; "code" for converter codes), so
the unit travels with the name into pandas, PlotJuggler or a spreadsheet and the
names stay plain identifiers (df.X_m):
    t_s, seq
    adc_<hal.adc_names[k]>_code ...         e.g. adc_gap1_code, adc_i_I1_code
    dac_<hal.dac_names[k]>_code ...         e.g. dac_I1_code
    X_m, theta_rad, Z_m, phi_rad, psi_rad   measured pose (deviation from the operating point)
    i_I1_A .. i_ID_A                        measured coil currents
    truth_X_m .. truth_psi_rad, truth_X_dot_m_per_s .. truth_psi_dot_rad_per_s,
    truth_i_I1_A .. truth_i_ID_A            (when /sim/truth exists)
    lateness_us, exec_us                    (when /maglev/timing exists)
Characters other than letters, digits, "_", "." and "-" in a configured channel
name become "_".

The topics are joined on row order: each is one message per loop sample, and
their t columns must match exactly (checked; a mismatch is refused).

CSV: one header line of the names, then integers as integers and floats as
"%.17g", so every value reads back bit-exact (float(text) == the logged
double).  Parquet: via pyarrow (imported only when asked for), int columns kept
as int32/uint64; each field's metadata holds its "unit" and its "source" (topic
and field in the log), and the file's metadata the log's config as "maglevd.config".

The table is written in blocks of rows, and to a temporary file in the output's
directory that replaces the output only once complete: a failed export never
leaves a partial file.
"""
import os
import re
import secrets

import numpy as np
import yaml

from hal.stage_names import COIL_NAMES, DOF_NAMES, dof_unit
from maglevd.log.reader import Log, LogError
from maglevd.tools.output_path import check_output_path

FORMATS = ("csv", "parquet")
BLOCK_ROWS = 50_000
TIMING_TOPIC = "/maglev/timing"


def timing_columns(log):
    """/maglev/timing columns of an open Log, or None when the log has no timing (lockstep runs)."""
    return log.columns(TIMING_TOPIC) if log.has(TIMING_TOPIC) else None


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


def _safe(name):
    return re.sub(r"[^0-9A-Za-z_.-]", "_", str(name))


def _flat_columns(log):
    """(n, [(name, unit, 1-D array, source)]) of the joined table; the arrays are views of Log.columns."""
    sample = log.columns("/maglev/sample")
    n = len(sample["t"])
    hal = log.config["hal"]
    cols = [("t_s", "s", sample["t"], "/maglev/sample t"), ("seq", "", sample["seq"], "/maglev/sample seq")]
    for field, names in (("adc", hal["adc_names"]), ("dac", hal["dac_names"])):
        cols += [(f"{field}_{_safe(names[k])}_code", "code", sample[field][:, k], f"/maglev/sample {field}[{k}]")
                 for k in range(sample[field].shape[1])]
    cols += [(f"{name}_{dof_unit(name)}", dof_unit(name), sample[name], f"/maglev/sample {name}") for name in DOF_NAMES]
    cols += [(f"i_{coil}_A", "A", sample["i"][:, k], f"/maglev/sample i[{k}]") for k, coil in enumerate(COIL_NAMES)]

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
        cols += [(f"truth_{name}_{dof_unit(name)}", dof_unit(name), truth[name], f"/sim/truth {name}")
                 for name in DOF_NAMES]
        cols += [(f"truth_{name}_dot_{dof_unit(name)}_per_s", f"{dof_unit(name)}/s", truth[name + "_dot"],
                  f"/sim/truth {name}_dot") for name in DOF_NAMES]
        cols += [(f"truth_i_{coil}_A", "A", truth["i"][:, k], f"/sim/truth i[{k}]")
                 for k, coil in enumerate(COIL_NAMES)]
    timing = timing_columns(log)
    if timing is not None:
        timing = joined(TIMING_TOPIC, timing)
        cols += [(name, "us", timing[name], f"{TIMING_TOPIC} {name}") for name in ("lateness_us", "exec_us")]
    names = [c[0] for c in cols]
    if len(set(names)) != len(names):
        raise LogError(f"{log.path}: hal.adc_names / hal.dac_names give duplicate column names: {names}")
    return n, cols


def _write_csv(f, n, cols, block_rows):
    row_fmt = ",".join("%d" if np.issubdtype(a.dtype, np.integer) else "%.17g" for _, _, a, _ in cols) + "\n"
    f.write((",".join(c[0] for c in cols) + "\n").encode())
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        # tolist: Python ints stay ints (uint64 seq exact), floats are the logged doubles
        rows = zip(*(a[start:stop].tolist() for _, _, a, _ in cols))
        f.write("".join([row_fmt % row for row in rows]).encode())


def _write_parquet(f, n, cols, block_rows, config_yaml):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("parquet export needs pyarrow, which is not installed: pip install pyarrow") from None
    schema = pa.schema([pa.field(name, pa.from_numpy_dtype(a.dtype), metadata={"unit": unit, "source": source})
                        for name, unit, a, source in cols], metadata={"maglevd.config": config_yaml})
    with pq.ParquetWriter(f, schema, compression="zstd") as writer:
        for start in range(0, max(n, 1), block_rows):
            stop = min(start + block_rows, n)
            writer.write_table(pa.table([pa.array(np.ascontiguousarray(a[start:stop])) for _, _, a, _ in cols],
                                        schema=schema))


def export_log(path, out, fmt, block_rows=BLOCK_ROWS):
    """Write the log at `path` as a flat table to `out`; fmt "csv" or "parquet".

    Returns {"rows": n, "columns": [names], "units": [units], "path": out}.  Raises LogError for a log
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
                if fmt == "csv":
                    _write_csv(f, n, cols, block_rows)
                else:
                    _write_parquet(f, n, cols, block_rows, yaml.safe_dump(log.config, sort_keys=False))
            os.replace(tmp, out)
        except BaseException:
            os.unlink(tmp)
            raise
    return {"rows": int(n), "columns": [c[0] for c in cols], "units": [c[1] for c in cols], "path": os.fspath(out)}
