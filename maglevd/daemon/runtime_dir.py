"""Where a running daemon keeps its control socket, lock and pid file.

The directory is private (mode 0700); the control socket inside it is 0600.
One daemon per directory: `maglevd run` holds an exclusive flock on
maglevd.lock for its lifetime, so a second one refuses cleanly.
"""
import fcntl
import os


class AlreadyRunning(RuntimeError):
    pass


def resolve(configured=None):
    if configured:
        return configured
    if os.environ.get("MAGLEVD_RUNTIME_DIR"):
        return os.environ["MAGLEVD_RUNTIME_DIR"]
    if os.environ.get("XDG_RUNTIME_DIR"):
        return os.path.join(os.environ["XDG_RUNTIME_DIR"], "maglevd")
    if os.geteuid() == 0 and os.path.isdir("/run") and os.access("/run", os.W_OK):
        return "/run/maglevd"
    return f"/tmp/maglevd-{os.getuid()}"


def ensure_private(path):
    os.makedirs(path, mode=0o700, exist_ok=True)
    os.chmod(path, 0o700)
    st = os.stat(path)
    if st.st_uid != os.getuid():
        raise PermissionError(f"{path}: runtime directory belongs to another user")
    return path


def control_endpoint(runtime_dir, configured=None):
    return configured or f"ipc://{os.path.join(runtime_dir, 'control.sock')}"


def ipc_path(endpoint):
    return endpoint[len("ipc://"):] if endpoint.startswith("ipc://") else None


class InstanceLock:
    """Exclusive lock + pid file; released when the process ends, even by kill -9."""

    def __init__(self, runtime_dir):
        self.path = os.path.join(runtime_dir, "maglevd.lock")
        self.pid_path = os.path.join(runtime_dir, "maglevd.pid")
        self._fd = None

    def acquire(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise AlreadyRunning(f"maglevd is already running (pid {read_pid(self.pid_path)}, "
                                 f"lock {self.path})") from None
        self._fd = fd
        with open(self.pid_path, "w") as f:
            f.write(f"{os.getpid()}\n")

    def release(self):
        if self._fd is not None:
            try:
                os.unlink(self.pid_path)
            except FileNotFoundError:
                pass
            os.close(self._fd)
            self._fd = None


def read_pid(pid_path):
    try:
        with open(pid_path) as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return None
