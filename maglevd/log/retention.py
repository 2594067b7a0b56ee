"""Retention of the daemon's log files: the newest files of one log name are
kept within a count and a total size; the open file is never deleted, nor a
file of another name.  A log name's files are the ones the daemon makes from
it (maglevd.daemon.lifecycle: NAME.mcap, NAME.1.mcap, NAME-0001.mcap, ...)."""
import os
import re
from dataclasses import dataclass


@dataclass(frozen=True)
class LogLimits:
    """What bounds the daemon's log (config `log:`); 0 = no limit."""
    log_path: str               # the name the daemon logs under
    keep_files: int = 0
    max_total_bytes: int = 0
    min_free_bytes: int = 0     # below this free space logging pauses; it resumes above RESUME_FACTOR x

    @classmethod
    def from_config(cls, log_path, log_config):
        return cls(log_path, log_config["keep_files"], int(log_config["max_total_mb"] * 1e6),
                   int(log_config["min_free_mb"] * 1e6))


RESUME_FACTOR = 1.2


def log_files(log_path):
    """The files of this log name in its directory, oldest first (by mtime)."""
    directory = os.path.dirname(os.path.abspath(log_path))
    base, ext = os.path.splitext(os.path.basename(log_path))
    ext = ext or ".mcap"
    pattern = re.compile(re.escape(base) + r"(-\d{4})?(\.\d+)?" + re.escape(ext) + "$")
    out = []
    for name in os.listdir(directory):
        if pattern.match(name):
            path = os.path.join(directory, name)
            try:
                out.append((os.path.getmtime(path), path))
            except OSError:                      # deleted meanwhile
                pass
    return [p for _, p in sorted(out)]


def enforce(log_path, open_path, keep_files, max_total_bytes):
    """Delete the oldest files of this log name beyond keep_files (0: no limit)
    or while they total more than max_total_bytes (0: no limit); returns the
    deleted paths.  open_path is never deleted."""
    files = [p for p in log_files(log_path) if os.path.abspath(p) != os.path.abspath(open_path)]
    sizes = {p: os.path.getsize(p) for p in files if os.path.exists(p)}
    total = sum(sizes.values()) + (os.path.getsize(open_path) if os.path.exists(open_path) else 0)
    deleted = []
    for p in files:
        over_count = keep_files and len(files) - len(deleted) + 1 > keep_files
        over_size = max_total_bytes and total > max_total_bytes
        if not (over_count or over_size):
            break
        try:
            os.remove(p)
        except OSError:
            continue
        total -= sizes.get(p, 0)
        deleted.append(p)
    return deleted


def free_bytes(path):
    """Free space (bytes, for an unprivileged writer) on the filesystem of path."""
    st = os.statvfs(os.path.dirname(os.path.abspath(path)))
    return st.f_bavail * st.f_frsize
