"""Where numba caches the kernels: one directory per state of the source code.

numba re-checks a cached function against its own file only: a kernel whose
callee changed in another file keeps the callee's old code, with its old array
offsets frozen in.  So every cache lives under a directory named by a hash of
every source file of hal/, sim_plant/ and maglevd/ (and by host name: nodes
sharing a home directory keep separate caches): any edit means a fresh
directory and a fresh compile, never stale code; the newest few are kept.
`configure()` runs from each package's __init__, before any kernel is defined.

The base directory: NUMBA_CACHE_DIR, else systemd's CACHE_DIRECTORY, else
$XDG_CACHE_HOME/maglevd or ~/.cache/maglevd.
"""
import contextlib
import fcntl
import hashlib
import os
import shutil
import socket
import sys

KEEP = 4
BASE_ENV = "MAGLEVD_KERNEL_CACHE_BASE"     # the base, as this process found it (its children inherit it)
_state = {}


def base_dir():
    for d in (os.environ.get(BASE_ENV), os.environ.get("NUMBA_CACHE_DIR"), os.environ.get("CACHE_DIRECTORY")):
        if d:
            return d
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "maglevd")


def sources_digest():
    """A hash of every .py file of the three packages (they sit side by side)."""
    if "digest" not in _state:
        top = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        h = hashlib.sha1()
        for pkg in ("hal", "sim_plant", "maglevd"):
            for folder, dirs, files in sorted(os.walk(os.path.join(top, pkg))):
                dirs[:] = sorted(d for d in dirs if d != "__pycache__")
                for name in sorted(files):
                    if name.endswith(".py"):
                        with open(os.path.join(folder, name), "rb") as f:
                            h.update(os.path.relpath(os.path.join(folder, name), top).encode() + f.read())
        _state["digest"] = h.hexdigest()[:16]
    return _state["digest"]


def _host():
    """This machine's name, in the directory name: nodes of a cluster that share a home
    directory must not write one numba cache at once (numba's cache is not safe for
    that: maglevd.campaign's workers)."""
    return _file_name(socket.gethostname()) or "host"


def _file_name(text):
    """text with everything but letters, digits and -_. as _: safe in a file name."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def cache_dir():
    return os.path.join(base_dir(), f"kernels-{sources_digest()}-{_host()}")


def _prune(base):
    try:
        mine = f"-{_host()}"            # another host's caches are its own to prune
        dirs = sorted((os.path.getmtime(os.path.join(base, n)), n) for n in os.listdir(base)
                      if n.startswith("kernels-") and n.endswith(mine))
    except OSError:
        return
    for _, n in dirs[:-KEEP]:
        shutil.rmtree(os.path.join(base, n), ignore_errors=True)


def configure():
    """Point numba's cache at this source state's directory (once per process)."""
    if _state.get("configured"):
        return
    _state["configured"] = True
    base = base_dir()
    d = cache_dir()
    try:
        os.makedirs(d, exist_ok=True)
        os.utime(d)                     # the newest in use survives pruning
    except OSError:
        return                          # no writable cache: numba's defaults
    os.environ[BASE_ENV] = base
    if sys.modules.get("numba") is not None:      # numba read its config already
        import numba.core.config as numba_config
        numba_config.CACHE_DIR = d
    else:                               # numba reads it when imported (not importing it here keeps
        os.environ["NUMBA_CACHE_DIR"] = d       # `maglevd status` and the other clients quick)
    _prune(base)


@contextlib.contextmanager
def compile_lock(name):
    """Held while this process compiles (or loads) the kernels called `name` into this
    machine's cache: another process asking for the same waits, then loads them from
    the cache instead of compiling them beside it (a campaign's workers start
    together; maglevd.campaign.runner.WarmUp).  Without a writable cache, no lock."""
    path = os.path.join(cache_dir(), "compiling-" + _file_name(name))
    try:
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)                    # releases the lock
