"""The systemd notify protocol (``man sd_notify``), without libsystemd.

A service started with ``Type=notify`` gets the address of systemd's
notification socket in ``$NOTIFY_SOCKET``: an absolute filesystem path, or a
name in the Linux abstract socket namespace written with a leading ``@``
(sent with a leading NUL byte instead).  The service talks to systemd by
sending one ``AF_UNIX``/``SOCK_DGRAM`` datagram per message; a message is
newline-separated ``KEY=VALUE`` assignments, e.g. ``READY=1\\nSTATUS=...\\n``.
The ones used here:

- ``READY=1``: start-up is finished; ``systemctl start`` returns only now.
- ``STOPPING=1``: the service is shutting down (on SIGTERM).
- ``STATUS=text``: free-form line shown by ``systemctl status``.
- ``MAINPID=pid``: the service's main process, if it is not the sender.
- ``WATCHDOG=1``: keep-alive.  With ``WatchdogSec=`` set, systemd exports
  ``$WATCHDOG_USEC`` (and ``$WATCHDOG_PID``, the process meant to ping) and
  kills/restarts the service when no ping arrives within that time.
  ``sd_watchdog_enabled(3)`` recommends pinging at half the interval.

When ``$NOTIFY_SOCKET`` is unset (run from a shell, under tests) every call
is a cheap no-op.  Sending never raises into the caller: a vanished socket
or a full queue is counted in :attr:`Notifier.errors` and otherwise ignored,
so notification trouble can never take the control loop down.

Why ``WATCHDOG=1`` is conditional: pinging from a timer thread that does not
look at the control loop only proves the *interpreter* is alive.  The loop
thread may be wedged (stuck in the card driver, spinning in a kernel, starved
of CPU) while a helper thread keeps pinging happily, and systemd would never
notice.  :class:`WatchdogPinger` therefore asks a caller-supplied
``is_fresh()`` — "has the loop's heartbeat advanced recently?" — before every
ping and withholds the ping when it has not, so a stalled loop lets the
watchdog expire and systemd restarts the daemon (``Restart=on-failure``).
"""
from __future__ import annotations

import math
import os
import socket
import threading
from collections.abc import Callable, Mapping

__all__ = ["Notifier", "WatchdogPinger", "watchdog_interval_s"]


def _socket_address(value: str | None) -> str | None:
    """The sendto() address for a $NOTIFY_SOCKET value, or None if unusable.

    Like sd_notify(3): an absolute path, or ``@name`` for the abstract
    namespace.  Anything else (empty, relative, ``vsock:``) disables notify.
    """
    if not value:
        return None
    if value.startswith("@"):
        if len(value) < 2:
            return None
        return "\0" + value[1:]
    if value.startswith("/"):
        return value
    return None


def watchdog_interval_s(environ: Mapping[str, str] | None = None) -> float | None:
    """Half of ``$WATCHDOG_USEC`` in seconds, or None when the watchdog is off.

    None when ``WATCHDOG_USEC`` is unset, not a positive integer, or when
    ``WATCHDOG_PID`` is set and is not this process (the watchdog is meant for
    someone else, e.g. we were forked or inherited the environment).
    """
    env = os.environ if environ is None else environ
    usec = env.get("WATCHDOG_USEC")
    if not usec:
        return None
    try:
        usec_value = int(usec)
    except ValueError:
        return None
    if usec_value <= 0:
        return None
    pid = env.get("WATCHDOG_PID")
    if pid:
        try:
            if int(pid) != os.getpid():
                return None
        except ValueError:
            return None
    return usec_value / 2e6


def _format_value(value: object) -> str:
    if value is True:
        return "1"
    if value is False:
        return "0"
    # One message is newline-separated assignments: a newline inside a value
    # would start a new (bogus) assignment.
    return str(value).replace("\r", " ").replace("\n", " ")


class Notifier:
    """A sender of sd_notify messages to ``$NOTIFY_SOCKET``.

    ``Notifier()`` reads ``os.environ``; pass ``environ`` to use another
    mapping (tests).  ``unset_environment=True`` removes NOTIFY_SOCKET,
    WATCHDOG_USEC and WATCHDOG_PID from ``os.environ`` afterwards, so child
    processes do not inherit them (as sd_notify's ``unset_environment``).

    Every method returns True when a datagram was sent, False otherwise
    (disabled, closed, or a send error — counted in :attr:`errors`, with
    the exception in :attr:`last_error`).  Thread-safe.
    """

    def __init__(self, environ: Mapping[str, str] | None = None, *, unset_environment: bool = False,
                 send_timeout_s: float = 1.0):
        env = os.environ if environ is None else environ
        self._environ = dict(env)
        self.address: str | None = _socket_address(env.get("NOTIFY_SOCKET"))
        self.errors = 0
        self.last_error: BaseException | None = None
        self._lock = threading.Lock()
        self._sock: socket.socket | None = None
        if self.address is not None:
            try:
                sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                # Bounded: a full systemd queue must not hang the caller forever.
                sock.settimeout(send_timeout_s)
                self._sock = sock
            except OSError as e:
                self._error(e)
                self.address = None
        if unset_environment and environ is None:
            for key in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"):
                os.environ.pop(key, None)

    @property
    def enabled(self) -> bool:
        """True when NOTIFY_SOCKET was usable and close() has not been called."""
        return self._sock is not None

    def _error(self, e: BaseException) -> None:
        self.errors += 1
        self.last_error = e

    def watchdog_interval_s(self) -> float | None:
        """:func:`watchdog_interval_s` for the environment this notifier was built from."""
        return watchdog_interval_s(self._environ)

    def send(self, message: str) -> bool:
        """Send one raw message (already ``KEY=VALUE\\n`` lines)."""
        if self._sock is None:
            return False
        data = message.encode("utf-8", "replace")
        with self._lock:
            sock = self._sock
            if sock is None:
                return False
            try:
                sock.sendto(data, self.address)
            except (OSError, ValueError) as e:   # gone, refused, queue full (timeout), path too long
                self._error(e)
                return False
        return True

    def notify(self, **fields: object) -> bool:
        """Send one message ``KEY=VALUE\\n`` per field, in the order given.

        True/False become 1/0; None values are skipped; newlines inside a
        value become spaces.
        """
        if self._sock is None:
            return False
        lines = []
        for key, value in fields.items():
            if not key or "=" in key or "\n" in key:
                raise ValueError(f"sd_notify: invalid field name {key!r}")
            if value is None:
                continue
            lines.append(f"{key}={_format_value(value)}\n")
        if not lines:
            return False
        return self.send("".join(lines))

    def ready(self, status: str | None = None, *, mainpid: int | None = None) -> bool:
        """``READY=1``, with ``STATUS=`` and ``MAINPID=`` when given."""
        return self.notify(READY=1, STATUS=status, MAINPID=mainpid)

    def stopping(self, status: str | None = None) -> bool:
        """``STOPPING=1`` (and ``STATUS=`` when given)."""
        return self.notify(STOPPING=1, STATUS=status)

    def watchdog(self) -> bool:
        """``WATCHDOG=1``: one keep-alive."""
        return self.notify(WATCHDOG=1)

    def status(self, text: str) -> bool:
        """``STATUS=text``: the line shown by ``systemctl status``."""
        return self.notify(STATUS=text)

    def close(self) -> None:
        """Close the socket; further calls are no-ops.  Idempotent."""
        with self._lock:
            sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()

    def __enter__(self) -> Notifier:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "enabled" if self.enabled else "disabled"
        return f"Notifier({state}, address={self.address!r}, errors={self.errors})"


class WatchdogPinger(threading.Thread):
    """Daemon thread: every ``interval_s``, ``WATCHDOG=1`` if ``is_fresh()``.

    ``is_fresh`` should answer "did the control loop's heartbeat advance
    recently?"; while it returns False (or raises) the ping is withheld and
    counted in :attr:`pings_withheld`, so systemd's watchdog fires if the loop
    stays stalled for ``WatchdogSec``.  :attr:`pings_sent` counts datagrams
    actually sent; :attr:`pings_failed` pings that were due but not sent (a
    send error, see ``notifier.errors``, or a disabled/closed notifier).
    ``stop()`` wakes the thread at once and joins it.
    """

    def __init__(self, notifier: Notifier, interval_s: float, is_fresh: Callable[[], bool], *,
                 name: str = "sd-watchdog"):
        if not (isinstance(interval_s, (int, float)) and math.isfinite(interval_s) and interval_s > 0):
            raise ValueError(f"WatchdogPinger: interval_s must be a positive number of seconds, got {interval_s!r}")
        super().__init__(name=name, daemon=True)
        self.notifier = notifier
        self.interval_s = float(interval_s)
        self.is_fresh = is_fresh
        self.pings_sent = 0
        self.pings_withheld = 0
        self.pings_failed = 0
        self.last_check_error: BaseException | None = None
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.wait(self.interval_s):
            try:
                fresh = bool(self.is_fresh())
            except Exception as e:   # a broken check means "not known alive"
                self.last_check_error = e
                fresh = False
            if not fresh:
                self.pings_withheld += 1
                continue
            if self.notifier.watchdog():
                self.pings_sent += 1
            else:
                self.pings_failed += 1

    def stop(self, timeout: float | None = 5.0) -> None:
        """Stop pinging; returns once the thread has ended (or ``timeout``)."""
        self._stop_event.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(timeout)
