"""The daemon's status as `maglevd status` and the telemetry show it, read from
the loop's shared arrays (maglevd.rt.shared) without stopping it."""
import time

from maglevd import __version__
from maglevd.controllers.table import NAMES
from maglevd.rt import shared as sh
from maglevd.safety import faults

TELEMETRY_KEYS = ("state", "controller", "rate_hz", "cycles", "overruns", "skipped", "dropped_log",
                  "dropped_telemetry", "samples_logged", "lateness_us", "exec_us")


def status_dict(d):
    """Everything `maglevd status` prints, for the running Daemon d."""
    st = d.status
    lat = sh.percentiles_us(d.timing[0])
    exe = sh.percentiles_us(d.timing[1])
    return {
        "state": sh.STATE_NAMES[int(st[sh.STATE])], "pid": d.pid, "version": __version__,
        "uptime_s": time.time() - d.started_at, "rate_hz": d.rate,
        "cycles": int(st[sh.CYCLES]), "overruns": int(st[sh.OVERRUNS]), "skipped": int(st[sh.SKIPPED]),
        "fault": faults.describe(d.loop.safety[1]),
        "lateness_us": {"p50": lat[0], "p99": lat[1], "p999": lat[2], "max": st[sh.LATE_MAX] / 1e3},
        "exec_us": {"p50": exe[0], "p99": exe[1], "p999": exe[2], "max": st[sh.EXEC_MAX] / 1e3},
        "samples_logged": d.drain.samples_logged, "dropped_log": d.drain.dropped,
        "log_writer_boosts": d.drain.log.nice.boosts, "log_paused": d.drain.paused, "paused_samples": d.drain.paused_samples,
        "log_error": str(d.drain.error) if d.drain.error else None,
        "dropped_telemetry": d.telemetry.dropped if d.telemetry else 0,
        "controller": NAMES[d.active_index()], "gains": d.config["controller"],
        "log_files": d.drain.files, "control_endpoint": d.control_endpoint,
        "telemetry_endpoint": d.telemetry.endpoint if d.telemetry else None,
        "realtime": d.features, "config": d.config_source,
        "t0_monotonic_ns": int(st[sh.T0_NS]),
    }


def telemetry_status(d):
    """The status as telemetry carries it: numbers and a few names, stamped with loop time."""
    st = status_dict(d)
    seq = int(d.status[sh.CYCLES]) - 1
    out = {k: st[k] for k in TELEMETRY_KEYS}
    out["timestamp"] = float(d.ring[seq % d.ring.shape[0], 0]) if seq >= 0 else 0.0
    out["state_code"] = int(d.status[sh.STATE])
    return out
