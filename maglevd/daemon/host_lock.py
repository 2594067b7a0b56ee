"""One host, several daemons: what each running maglevd holds on this host.

Every instance on the host shares one directory (host_dir()).  In it an
instance claims its loop CPU (cpu-<n>.claim) and each TCP port it binds
(port-<n>.claim) by holding an exclusive flock on the file, and writes who it
is into the file.  A second instance that finds a claim locked is refused with
a HostConflict naming the first.  The kernel drops a flock when its owner
exits, even by SIGKILL, so a killed instance's claims are free at once.

Claim files are never unlinked (unlinking a flock'ed file lets two owners lock
two inodes of one name); a free file's stale text is overwritten by its next
owner.  The RT-throttling reference count (rt_host) lives in the same directory.
"""
import fcntl
import json
import os
import time

from maglevd.daemon.runtime_dir import AlreadyRunning


class HostConflict(AlreadyRunning):
    """A CPU or port that another live maglevd on this host has claimed."""


def host_dir():
    """The directory every instance on this host shares: $MAGLEVD_HOST_DIR, else
    /run/maglevd-host (root), else /tmp/maglevd-host-<uid>.  Created 0700; it
    must belong to this user."""
    path = os.environ.get("MAGLEVD_HOST_DIR") or (
        "/run/maglevd-host" if os.geteuid() == 0 and os.access("/run", os.W_OK)
        else f"/tmp/maglevd-host-{os.getuid()}")
    os.makedirs(path, mode=0o700, exist_ok=True)
    if os.stat(path).st_uid != os.geteuid():
        raise PermissionError(f"{path}: maglevd host directory belongs to another user")
    return path


def loop_cpu(config_cpu):
    """The CPU the loop thread pins itself to: daemon.cpu, or for -1 the last CPU
    of this process's affinity mask (ask before the mask is narrowed)."""
    return max(os.sched_getaffinity(0)) if config_cpu < 0 else config_cpu


def tcp_port(endpoint):
    """The port of a tcp://host:port endpoint; None for ipc/inproc or a wildcard port."""
    if not endpoint.startswith("tcp://"):
        return None
    port = endpoint.rsplit(":", 1)[-1]
    return int(port) if port.isdigit() and int(port) else None


def ports_from_config(config, control_endpoint):
    """{config key: TCP port} for every fixed TCP port a daemon with this config
    binds (ipc endpoints, port 0 and wildcards claim nothing)."""
    tel, fox = config["telemetry"], config["foxglove"]
    ports = {"daemon.control_endpoint": tcp_port(control_endpoint)}
    if tel["enabled"]:
        ports["telemetry.endpoint"] = tcp_port(tel["endpoint"])
        if fox["enabled"]:
            ports["foxglove.port"] = fox["port"]
    return {key: port for key, port in ports.items() if port}


def describe_owner(info):
    """'maglevd pid 1234 (runtime dir ..., config ..., since ...)' from a claim's text."""
    if not info:
        return "another maglevd (its claim is being written)"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.get("since", 0)))
    return (f"maglevd pid {info.get('pid')} (runtime dir {info.get('runtime_dir')}, "
            f"config {info.get('config') or '-'}, since {since})")


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def read_owner(path, wait_s=0.5):
    """The text of a locked claim file, {} if unreadable.  Its owner writes it just
    after taking the lock, so wait briefly for text naming a live process."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            with open(path) as f:
                info = json.loads(f.read())
            if _alive(int(info["pid"])) or time.monotonic() > deadline:
                return info
        except (OSError, ValueError, KeyError, TypeError):
            if time.monotonic() > deadline:
                return {}
        time.sleep(0.01)


def try_lock(path, text):
    """An fd holding an exclusive flock on path, with `text` written into it; None if
    another open file (another instance) holds the lock."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.pwrite(fd, text.encode(), 0)
    return fd


class HostClaim:
    """The loop CPU and TCP ports one instance holds on this host.

        claim = HostClaim.acquire(cpu=1, ports={"telemetry.endpoint": 9872}, runtime_dir=..., config=...)
        ...
        claim.release()          # or `with HostClaim.acquire(...):`; the end of the process also frees it

    acquire claims all or nothing and raises HostConflict naming the first owner."""

    def __init__(self, directory, cpu, ports, fds):
        self.directory, self.cpu, self.ports, self._fds = directory, cpu, dict(ports), fds

    @classmethod
    def acquire(cls, cpu, ports, runtime_dir, config, directory=None):
        """cpu: the resolved loop CPU (loop_cpu()), or None to claim none; ports:
        {config key: TCP port}, e.g. ports_from_config(config, control_endpoint)."""
        seen = {}
        for key, port in ports.items():
            if port in seen:
                raise HostConflict(f"{seen[port]} and {key} both use TCP port {port}; set {key} to another port")
            seen[port] = key
        directory = directory or host_dir()
        wanted = [] if cpu is None else [(f"cpu-{cpu}", "loop CPU", f"CPU {cpu}", "daemon.cpu", "CPU")]
        wanted += [(f"port-{port}", key, f"TCP port {port} ({key})", key, "port") for key, port in ports.items()]
        info = {"pid": os.getpid(), "runtime_dir": runtime_dir, "config": config, "since": time.time()}
        fds = []
        for name, role, what, key, unit in wanted:
            path = os.path.join(directory, name + ".claim")
            fd = try_lock(path, json.dumps(dict(info, role=role)))
            if fd is None:
                cls(directory, cpu, ports, fds).release()
                owner = read_owner(path)
                raise HostConflict(f"{what} is the {owner.get('role', 'claim')} of {describe_owner(owner)}; "
                                   f"set {key} to another {unit} or stop it")
            fds.append(fd)
        return cls(directory, cpu, ports, fds)

    def describe(self):
        """What this instance holds, for the daemon's feature report."""
        held = ([f"CPU {self.cpu}"] if self.cpu is not None else []) + \
            [f"port {port} ({key})" for key, port in self.ports.items()]
        return f"{', '.join(held) or 'nothing'} in {self.directory}"

    def release(self):
        """Free every claim (the files stay, emptied)."""
        while self._fds:
            fd = self._fds.pop()
            os.ftruncate(fd, 0)
            os.close(fd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
