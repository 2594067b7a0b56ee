"""A campaign's results: a Parquet dataset under DIR, written as rows arrive.

    DIR/campaign.yaml            the spec as given
    DIR/campaign.json            what ran: spec path, keys, duration, seed, runs, versions, git revision
    DIR/results/part-*.parquet   one file per finished batch (a crash keeps every finished one)
    DIR/logs/run-<id>.mcap       with --keep-logs / --keep-failing

Each part carries the same metadata in its Parquet schema (key b"maglevd.campaign").
"""
import json
import os
import subprocess
import uuid

import pyarrow as pa
import pyarrow.parquet as pq

META_KEY = b"maglevd.campaign"


def git_revision():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        rev = r.stdout.strip() if r.returncode == 0 else ""
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + ("+dirty" if rev and dirty else "") if rev else "unknown (not a git checkout)"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions():
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for name in ("maglevd", "numpy", "numba", "scipy", "dask", "distributed", "pyarrow"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


class ResultStore:
    def __init__(self, directory, campaign=None, resume=False):
        """Open DIR for a campaign (campaign=None: for reading)."""
        self.dir = directory
        self.results = os.path.join(directory, "results")
        self.meta = None
        if campaign is None:
            with open(os.path.join(directory, "campaign.json")) as f:
                self.meta = json.load(f)
            return
        os.makedirs(self.results, exist_ok=True)
        if self.parts() and not resume:
            raise FileExistsError(f"{directory}: has results already; --resume continues it, or choose another --out")
        meta = {"spec": campaign.source, "keys": campaign.keys, "duration_s": campaign.duration_s,
                "seed": campaign.seed, "runs": len(campaign.runs), "limits": [lim.text for lim in campaign.limits],
                "spec_dir": campaign.spec_dir, "overrides": campaign.overrides, "saltelli": campaign.saltelli,
                "grid_keys": campaign.grid_keys,
                "versions": versions(), "git_revision": git_revision()}
        if resume and os.path.exists(os.path.join(directory, "campaign.json")):
            with open(os.path.join(directory, "campaign.yaml")) as f:
                if f.read() != campaign.text:
                    raise ValueError(f"{directory}: --resume with a different spec than the one it was started with")
        with open(os.path.join(directory, "campaign.yaml"), "w") as f:
            f.write(campaign.text)
        with open(os.path.join(directory, "campaign.json"), "w") as f:
            json.dump(meta, f, indent=2)
        self.meta = meta
        self.param_types = _param_types(campaign)

    def parts(self):
        """The finished part files (not one being written: those are hidden until renamed)."""
        if not os.path.isdir(self.results):
            return []
        return sorted(os.path.join(self.results, n) for n in os.listdir(self.results)
                      if n.endswith(".parquet") and not n.startswith("."))

    def done_ids(self):
        """Run ids that have a row already."""
        return {i for f in self.parts() for i in pq.read_table(f, columns=["run_id"]).column("run_id").to_pylist()}

    def write(self, rows):
        """One part file of finished rows (dicts); atomic (written beside, then renamed)."""
        if not rows:
            return
        columns = {}
        for key in sorted({k for r in rows for k in r}, key=_column_order):
            values = [r.get(key) for r in rows]
            columns[key] = pa.array(values, type=_type_of(key, values, getattr(self, "param_types", {})))
        table = pa.table(columns).replace_schema_metadata({META_KEY: json.dumps(self.meta).encode()})
        name = f"part-{uuid.uuid4().hex}.parquet"
        tmp = os.path.join(self.results, "." + name)
        pq.write_table(table, tmp)
        os.replace(tmp, os.path.join(self.results, name))

    def table(self):
        """Every finished row, one table (pyarrow), sorted by run id."""
        files = self.parts()
        if not files:
            return None
        tables = [pq.read_table(f) for f in files]
        table = pa.concat_tables(tables, promote_options="default")
        return table.sort_by("run_id")

    def rows(self):
        t = self.table()
        return [] if t is None else t.to_pylist()


def _param_types(campaign):
    types = {}
    for key in campaign.keys:
        values = [r.params.get(key) for r in campaign.runs]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        types["param:" + key] = pa.float64() if numeric else pa.string()
    return types


def _type_of(key, values, param_types):
    if key in param_types:
        return param_types[key]
    if key in ("run_id", "seed", "fault_sample", "samples", "design:column", "design:row"):
        return pa.int64()
    if key in ("fault", "invalid", "worker", "design:matrix"):
        return pa.string()
    return pa.float64()


def _column_order(key):
    first = ("run_id", "seed", "invalid")
    if key in first:
        return (0, first.index(key), key)
    return (1, 0, key) if key.startswith("param:") else (2, 0, key)
