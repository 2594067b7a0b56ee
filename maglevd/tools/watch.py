"""`maglevd watch`: a live terminal view of the daemon's ZeroMQ telemetry.

Connects a SUB socket to the telemetry endpoint (default ``tcp://127.0.0.1:9872``), subscribes to
``maglev/`` and decodes the multipart ``[topic, msgpack payload]`` messages published by
``maglevd.net.telemetry`` (or by a log replay):

- ``maglev/sample`` (decimated, ~1 kHz): pose, ref, error, coil currents/commands, DAC volts, timing;
- ``maglev/status`` (2 Hz): state, controller, loop rate, counters and lateness/exec percentiles.

On a terminal the view is redrawn in place with ``rich`` (:class:`rich.live.Live`) at <= 10 Hz and
``q`` quits; when the output is not a terminal one plain-text snapshot line is printed per redraw
(1 Hz by default). The frame is built by the pure functions :func:`frame` / :func:`render`, so it
can be tested without sockets. The options are defined once, in :func:`add_arguments`.
"""
import argparse
import collections
import io
import math
import os
import select
import sys
import time

from rich.console import Console, Group
from rich.live import Live
from rich.segment import Segment
from rich.table import Table
from rich.text import Text

from hal.stage_names import COIL_NAMES, DOF_NAMES

DEFAULT_ENDPOINT = "tcp://127.0.0.1:9872"
TOPIC_PREFIX = b"maglev/"
TOPIC_SAMPLE = b"maglev/sample"
TOPIC_STATUS = b"maglev/status"

LINEAR_DOFS = frozenset(("X", "Z"))

DEFAULT_CLAMP_V = 9.0             # the DAC clamp when the caller does not pass controller.current_loop.clamp_v
CLAMP_FRACTION = 0.999            # |V| >= 0.999 * clamp counts as "at the clamp"
ERROR_FULL_SCALE_UM = 10.0        # error bar full scale, linear DOFs (µm)
ERROR_FULL_SCALE_URAD = 100.0     # error bar full scale, angular DOFs (µrad)

STALE_S = 2.0                     # "no telemetry" after this long without a message
ONCE_TIMEOUT_S = 5.0              # once=True gives up after this long
MAX_REFRESH_HZ = 10.0
RATE_WINDOW_S = 1.0               # samples/s measured over this sliding window
MAX_DRAIN_PER_TICK = 20000        # messages handled between two redraw checks
MIN_LAYOUT_WIDTH = 64             # narrower terminals see the frame laid out this wide, cut on the right

EXIT_OK = 0
EXIT_NO_TELEMETRY = 1
EXIT_BAD_INPUT = 2

STATE_STYLE = {"running": "green", "armed": "cyan", "idle": "cyan", "stopping": "yellow", "stopped": "yellow",
               "fault": "bold red"}


# ----------------------------------------------------------------------------------------------
# receive-side bookkeeping
# ----------------------------------------------------------------------------------------------

class WatchState:
    """What the watcher knows: the last sample and status, counters, the receive rate."""

    def __init__(self, endpoint, now, clamp_v=DEFAULT_CLAMP_V):
        self.endpoint = endpoint
        self.clamp_v = clamp_v    # passed through to the snapshot (the telemetry does not carry it)
        self.t_start = now
        self.sample = None
        self.status = None
        self.samples = 0
        self.statuses = 0
        self.bad = 0              # undecodable payloads or non-map payloads
        self.other = 0            # messages on other maglev/ topics
        self.seq_gaps = 0         # estimated samples missed between consecutive seq numbers
        self.seq_resets = 0       # seq went backwards (daemon or replay restarted)
        self.last_rx = None
        self.last_sample_rx = None
        self.last_status_rx = None
        self._last_seq = None
        self._seq_step = None
        self._window = collections.deque()
        self._first_sample_rx = None

    @property
    def complete(self):
        return self.sample is not None and self.status is not None

    def ingest(self, topic, payload, now):
        """Handle one received message; returns True if it was decoded."""
        import msgpack
        try:
            msg = msgpack.unpackb(payload, raw=False, strict_map_key=False)
        except Exception:
            self.bad += 1
            return False
        if not isinstance(msg, dict):
            self.bad += 1
            return False
        self.last_rx = now
        if topic == TOPIC_SAMPLE:
            self._on_sample(msg, now)
        elif topic == TOPIC_STATUS:
            self.status = msg
            self.statuses += 1
            self.last_status_rx = now
        else:
            self.other += 1
        return True

    def _on_sample(self, msg, now):
        self.sample = msg
        self.samples += 1
        self.last_sample_rx = now
        if self._first_sample_rx is None:
            self._first_sample_rx = now
        self._window.append(now)
        seq = msg.get("seq")
        if isinstance(seq, int) and not isinstance(seq, bool):
            if self._last_seq is not None:
                step = seq - self._last_seq
                if step <= 0:
                    self.seq_resets += 1
                elif self._seq_step is None or step < self._seq_step:
                    self._seq_step = step          # decimation step = smallest positive increment
                elif step > self._seq_step:
                    self.seq_gaps += step // self._seq_step - 1
            self._last_seq = seq

    def rx_rate(self, now):
        """Samples per second received over the last RATE_WINDOW_S (None until measurable)."""
        while self._window and self._window[0] < now - RATE_WINDOW_S:
            self._window.popleft()
        if self._first_sample_rx is None:
            return None
        span = min(RATE_WINDOW_S, now - self._first_sample_rx)
        if span < 0.2:
            return None
        return len(self._window) / span

    def snapshot(self, now, wall_time=None, force_stale=False, color=True):
        """A plain dict of everything :func:`render` shows (no live objects, so it can be faked in tests)."""
        ref = self.last_rx if self.last_rx is not None else self.t_start
        age = max(0.0, now - ref)

        def since(t):
            return None if t is None else max(0.0, now - t)
        return {
            "endpoint": self.endpoint,
            "wall_time": time.time() if wall_time is None else wall_time,
            "sample": self.sample,
            "status": self.status,
            "rx_rate_hz": self.rx_rate(now),
            "samples": self.samples,
            "statuses": self.statuses,
            "bad": self.bad,
            "seq_gaps": self.seq_gaps,
            "seq_resets": self.seq_resets,
            "age_s": age,
            "sample_age_s": since(self.last_sample_rx),
            "status_age_s": since(self.last_status_rx),
            "ever_received": self.last_rx is not None,
            "stale": bool(force_stale or age >= STALE_S),
            "color": color,
            "clamp_v": self.clamp_v,
        }


# ----------------------------------------------------------------------------------------------
# rendering (pure)
# ----------------------------------------------------------------------------------------------

def _f(x):
    """A finite float, or None."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _get(d, *keys):
    """d[k1][k2]..., or None where a level is missing or not a dict."""
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def _num(x, fmt, missing="-"):
    v = _f(x)
    return missing if v is None else format(v, fmt)


def _int(x, missing="-"):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return missing
    return str(int(x))


def _scaled(x):
    v = _f(x)
    return None if v is None else v * 1e6       # m -> µm, rad -> µrad


def _bar(value, full_scale, width):
    """A centred bar: '|' at zero, '#' towards the value, '<'/'>' when beyond full scale."""
    width = max(3, width | 1)
    half = width // 2
    cells = ["·"] * width
    cells[half] = "|"
    v = _f(value)
    if v is None:
        cells[half] = "?"
        return "[" + "".join(cells) + "]"
    frac = v / full_scale
    n = min(half, int(round(abs(frac) * half)))
    sign = 1 if frac > 0 else -1
    for i in range(1, n + 1):
        cells[half + sign * i] = "#"
    if abs(frac) > 1.0:
        cells[-1 if sign > 0 else 0] = ">" if sign > 0 else "<"
    return "[" + "".join(cells) + "]"


def _odd_down(n):
    return n if n % 2 else n - 1


def _clamp_v(snap):
    v = _f(snap.get("clamp_v"))
    return v if v is not None and v > 0 else DEFAULT_CLAMP_V


def _clamped(v, clamp_v):
    v = _f(v)
    return v is not None and abs(v) >= CLAMP_FRACTION * clamp_v


def _percentiles(d):
    return " ".join(f"{label} {_num(_get(d, key), '.1f')}"
                    for label, key in (("p50", "p50"), ("p99", "p99"), ("p99.9", "p999"), ("max", "max")))


def _clock(wall):
    w = _f(wall)
    return "--:--:--" if w is None else time.strftime("%H:%M:%S", time.localtime(w))


def _no_telemetry_text(snapshot):
    text = f"no telemetry from {snapshot.get('endpoint', '?')} (is maglevd running?)"
    age = _f(snapshot.get("age_s"))
    if snapshot.get("ever_received") and age is not None:
        text += f"; last message {age:.1f} s ago"
    return text


def _is_stale(snapshot):
    stale = snapshot.get("stale")
    if stale is None:
        age = _f(snapshot.get("age_s"))
        stale = age is not None and age >= STALE_S
    return bool(stale)


def render(snapshot: dict, width: int, tty: bool) -> str:
    """Render a snapshot (see WatchState.snapshot) as text.

    tty=True: the multi-line :func:`frame` as a terminal would show it (ANSI colour unless
    snapshot["color"] is False), no line wider than `width`. tty=False: exactly one plain-text
    line without escape codes (`width` is ignored so log lines stay complete).
    """
    if not tty:
        return _render_line(snapshot)
    width = int(width) if width and width > 0 else 80
    console = Console(file=io.StringIO(), width=width, force_terminal=True, highlight=False,
                      color_system="standard" if snapshot.get("color", True) else None)
    console.print(frame(snapshot, width))
    return console.file.getvalue().rstrip("\n")


def _render_line(snap):
    sample, status = snap.get("sample"), snap.get("status")
    head = _clock(snap.get("wall_time"))
    if _is_stale(snap):
        return f"{head} {_no_telemetry_text(snap)}"
    if sample is None and status is None:
        return f"{head} waiting for telemetry from {snap.get('endpoint', '?')}"
    parts = [head,
             f"state={_get(status, 'state') or '?'}",
             f"ctrl={_get(status, 'controller') or '?'}",
             f"rate={_num(_get(status, 'rate_hz'), '.0f')}Hz",
             f"rx={_num(snap.get('rx_rate_hz'), '.1f')}/s",
             f"seq={_int(_get(sample, 'seq'))}"]
    parts.append("pose[um|urad] " + " ".join(
        f"{d}={_num(_scaled(_get(sample, 'pose', d)), '+.3f')}" for d in DOF_NAMES))
    parts.append("err " + " ".join(f"{d}={_num(_scaled(_get(sample, 'error', d)), '+.3f')}" for d in DOF_NAMES))
    parts.append("i[A] " + " ".join(f"{c}={_num(_get(sample, 'i', c), '+.3f')}" for c in COIL_NAMES))
    parts.append("i_cmd[A] " + " ".join(f"{c}={_num(_get(sample, 'i_cmd', c), '+.3f')}" for c in COIL_NAMES))
    parts.append("dac[V] " + " ".join(f"{c}={_num(_get(sample, 'dac_v', c), '+.2f')}" for c in COIL_NAMES))
    clamped = [c for c in COIL_NAMES if _clamped(_get(sample, "dac_v", c), _clamp_v(snap))]
    if clamped:
        parts.append("CLAMP=" + ",".join(clamped))
    for name, key in (("lat_us", "lateness_us"), ("exec_us", "exec_us")):
        d = _get(status, key)
        parts.append(f"{name}(p50/p99/max)=" + "/".join(_num(_get(d, k), ".1f") for k in ("p50", "p99", "max")))
    parts.append(f"overruns={_int(_get(status, 'overruns'))}")
    parts.append(f"drop_log={_int(_get(status, 'dropped_log'))}")
    parts.append(f"drop_tel={_int(_get(status, 'dropped_telemetry'))}")
    parts.append(f"rx_gaps={_int(snap.get('seq_gaps'))}")
    if sample is None:
        parts.append("(no maglev/sample yet)")
    if status is None:
        parts.append("(no maglev/status yet)")
    return " ".join(parts)


def _line(*parts):
    """One line of styled text (parts: str or (str, style)), cut rather than wrapped when too long."""
    return Text.assemble(*parts, no_wrap=True, overflow="ellipsis")


def _table(*headers):
    """A borderless table whose first column starts at the left edge; headers ending in '>' are right-justified."""
    table = Table(box=None, pad_edge=False, show_edge=False, header_style="bold")
    for h in headers:
        right = h.endswith(">")
        table.add_column(h.rstrip(">"), justify="right" if right else "left", no_wrap=True, overflow="ellipsis")
    return table


class _CutRight:
    """Renders `renderable` at least `min_width` wide and cuts each line to the available width
    (instead of letting tables squeeze their columns on a narrow terminal)."""

    def __init__(self, renderable, min_width):
        self.renderable, self.min_width = renderable, min_width

    def __rich_console__(self, console, options):
        width = options.max_width
        lines = console.render_lines(self.renderable, options.update_width(max(width, self.min_width)), pad=False)
        for line in lines:
            yield from Segment.adjust_line_length(line, width, pad=False)
            yield Segment.line()


def frame(snap: dict, width: int = 80):
    """The terminal view of a snapshot as a rich renderable, laid out for `width` columns."""
    width = max(int(width) if width and width > 0 else 80, MIN_LAYOUT_WIDTH)
    sample, status = snap.get("sample"), snap.get("status")
    endpoint = snap.get("endpoint", "?")
    head = Table.grid(expand=True)
    head.add_column(no_wrap=True, overflow="ellipsis")
    head.add_column(justify="right", no_wrap=True)
    head.add_row(Text(f"maglevd watch  {endpoint}", style="bold"), _clock(snap.get("wall_time")))
    parts = [head]
    if _is_stale(snap):
        parts.append(_line((f" {_no_telemetry_text(snap)} ", "reverse yellow")))
    elif sample is None and status is None:
        parts.append(_line((f"waiting for telemetry from {endpoint} ...", "dim")))
    if sample is None and status is None:
        return _CutRight(Group(*parts), MIN_LAYOUT_WIDTH)

    state = _get(status, "state")
    status_age = _f(snap.get("status_age_s"))
    note = ""
    if status is None:
        note = ("  (no maglev/status yet)", "yellow")
    elif status_age is not None and status_age >= STALE_S:
        note = (f"  (status {status_age:.1f} s old)", "yellow")
    parts.append(_line("state ", (str(state).upper() if state else "?", STATE_STYLE.get(str(state), "")),
                       f"   controller {_get(status, 'controller') or '?'}"
                       f"   rate {_num(_get(status, 'rate_hz'), '.0f')} Hz"
                       f"   cycles {_int(_get(status, 'cycles'))}", note))
    parts.append(_line(f"rx {_num(snap.get('rx_rate_hz'), '.1f')} samples/s"
                       f"   seq {_int(_get(sample, 'seq'))}"
                       f"   t {_num(_get(sample, 'timestamp'), '.3f')} s",
                       ("  (no maglev/sample yet)", "yellow") if sample is None else ""))
    parts.append(Text())

    # pose / error, bars of the error (narrow terminal: no ref column)
    columns = ("pose", "ref", "error") if width >= 80 else ("pose", "error")
    bar_w = _odd_down(max(11, min(41, width - 6 - 15 * len(columns) - 4)))
    pose = _table("DOF", *(k + ">" for k in columns),
                  f"error (±{ERROR_FULL_SCALE_UM:g} µm | ±{ERROR_FULL_SCALE_URAD:g} µrad)")
    for d in DOF_NAMES:
        unit, fs = ("µm  ", ERROR_FULL_SCALE_UM) if d in LINEAR_DOFS else ("µrad", ERROR_FULL_SCALE_URAD)
        vals = [_scaled(_get(sample, k, d)) for k in columns]
        over = vals[-1] is not None and abs(vals[-1]) > fs
        pose.add_row(d, *(f"{_num(v, '+.3f')} {unit}" for v in vals),
                     Text(_bar(vals[-1], fs, bar_w), style="yellow" if over else ""))
    parts += [pose, Text()]

    # coils, bars of the DAC volts against the clamp
    clamp_v = _clamp_v(snap)
    bar_w = _odd_down(max(11, min(41, width - 6 - 9 - 11 - 9 - 14)))
    coils = _table("coil", "i (A)>", "i_cmd (A)>", "dac (V)>", f"dac (±{clamp_v:g} V clamp)", "")
    for coil in COIL_NAMES:
        v = _get(sample, "dac_v", coil)
        marker = Text("CLAMP" + ("+" if _f(v) > 0 else "-"), style="bold red") if _clamped(v, clamp_v) else ""
        coils.add_row(coil, _num(_get(sample, "i", coil), "+.3f"), _num(_get(sample, "i_cmd", coil), "+.3f"),
                      _num(v, "+.2f"), Text(_bar(v, clamp_v, bar_w)), marker)
    parts += [coils, Text()]

    # timing and counters (a counter above zero in red)
    def counter(label, value):
        bad = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
        return (f"{label} {_int(value)}", "red" if bad else "")
    counters = [counter("overruns", _get(status, "overruns")),
                counter("dropped log", _get(status, "dropped_log")),
                counter("dropped telemetry", _get(status, "dropped_telemetry")),
                counter("rx gaps", snap.get("seq_gaps")),
                counter("bad msgs", snap.get("bad"))]
    parts += [
        _line(("timing (µs)", "bold"),
              f"   last sample: lateness {_num(_get(sample, 'timing', 'lateness_us'), '.1f')}"
              f"  exec {_num(_get(sample, 'timing', 'exec_us'), '.1f')}"),
        _line(f"  lateness  {_percentiles(_get(status, 'lateness_us'))}"),
        _line(f"  exec      {_percentiles(_get(status, 'exec_us'))}"),
        _line("  ", *[p for c in counters for p in (c, "   ")][:-1]),
    ]
    return _CutRight(Group(*parts), MIN_LAYOUT_WIDTH)


# ----------------------------------------------------------------------------------------------
# the keyboard: `q` quits
# ----------------------------------------------------------------------------------------------

class QuitKey:
    """Watches a file descriptor for the `q` key without blocking.

    On a terminal the fd is switched to cbreak mode (keys arrive without Enter and are not echoed;
    Ctrl-C still interrupts) until :meth:`close`, which restores the saved settings. Any other fd
    (a pipe in tests) is just read.
    """

    def __init__(self, fd):
        self.fd = fd
        self.eof = False
        self._saved = None
        if os.isatty(fd):
            import termios
            import tty
            self._saved = termios.tcgetattr(fd)
            tty.setcbreak(fd)

    def pressed(self):
        """Consume the keys waiting on the fd; True if `q` or `Q` was among them."""
        if self.eof or not select.select([self.fd], [], [], 0)[0]:
            return False
        data = os.read(self.fd, 1024)
        self.eof = not data
        return b"q" in data.lower()

    def close(self):
        """Restore the terminal settings (once; harmless for a pipe)."""
        if self._saved is not None:
            import termios
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None


def _foreground_tty(stream):
    """The fd of `stream` if it is a terminal and we are its foreground job (changing a terminal's
    mode from a background job would stop us with SIGTTOU), else None."""
    try:
        fd = stream.fileno()
        return fd if os.isatty(fd) and os.tcgetpgrp(fd) == os.getpgrp() else None
    except (AttributeError, ValueError, OSError):
        return None


# ----------------------------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------------------------

def _isatty(stream):
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def run_watch(endpoint: str = DEFAULT_ENDPOINT, duration_s: float | None = None, once: bool = False,
              stream=None, *, timeout_s: float = ONCE_TIMEOUT_S, refresh_hz: float | None = None,
              clamp_v: float = DEFAULT_CLAMP_V, keys_fd: int | None = None) -> int:
    """Watch the telemetry at `endpoint` on `stream` (default stdout); returns an exit code.

    duration_s: stop (exit 0) after this many seconds; None runs until `q` or Ctrl-C (exit 0).
    once: print one snapshot as soon as a maglev/sample and a maglev/status have arrived and
    return 0, or after `timeout_s` return 1 (printing what there is, or the no-telemetry line).
    refresh_hz: redraw rate, capped at 10 Hz; default 10 Hz on a terminal, 1 Hz otherwise.
    clamp_v: the DAC clamp (config controller.current_loop.clamp_v) the DAC bars and CLAMP marks use.
    keys_fd: where `q` is read from; default stdin when it and `stream` are terminals (not with once).
    """
    import zmq

    stream = sys.stdout if stream is None else stream
    tty = _isatty(stream)
    color = tty and "NO_COLOR" not in os.environ
    if refresh_hz is None:
        refresh_hz = MAX_REFRESH_HZ if tty else 1.0
    period = 1.0 / min(max(float(refresh_hz), 0.1), MAX_REFRESH_HZ)

    ctx = zmq.Context()
    sock = ctx.socket(zmq.SUB)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVHWM, 100000)
    try:
        sock.connect(endpoint)
    except zmq.ZMQError as e:
        sock.close()
        ctx.term()
        print(f"maglevd watch: error: cannot connect to {endpoint!r}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    sock.setsockopt(zmq.SUBSCRIBE, TOPIC_PREFIX)
    poller = zmq.Poller()
    poller.register(sock, zmq.POLLIN)

    start = time.monotonic()
    state = WatchState(endpoint, start, clamp_v=clamp_v)
    console = Console(file=stream, force_terminal=True, highlight=False,
                      color_system="auto" if color else None) if tty else None
    live = Live(console=console, auto_refresh=False, redirect_stdout=False, redirect_stderr=False) \
        if tty and not once else None                   # redraw in place
    if keys_fd is None and live is not None:
        keys_fd = _foreground_tty(sys.stdin)
    keys = None

    def draw(snapshot):
        if live is not None:
            live.update(frame(snapshot, console.width), refresh=True)
        elif console is not None:
            console.print(frame(snapshot, console.width))
        else:
            stream.write(render(snapshot, 0, False) + "\n")
            stream.flush()

    def drain():
        for _ in range(MAX_DRAIN_PER_TICK):
            try:
                parts = sock.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            if len(parts) >= 2:
                state.ingest(parts[0], parts[1], time.monotonic())
            else:
                state.bad += 1

    try:
        if live is not None:
            live.start()
        if keys_fd is not None:
            keys = QuitKey(keys_fd)
            poller.register(keys_fd, zmq.POLLIN)        # a key press wakes the loop at once
        next_draw = start
        while True:
            now = time.monotonic()
            if once:
                if state.complete:
                    draw(state.snapshot(now, color=color))
                    return EXIT_OK
                if now - start >= timeout_s:
                    draw(state.snapshot(now, force_stale=state.last_rx is None, color=color))
                    return EXIT_NO_TELEMETRY
                wake = start + timeout_s
            else:
                if duration_s is not None and now - start >= duration_s:
                    draw(state.snapshot(now, color=color))
                    return EXIT_OK
                if now >= next_draw:
                    draw(state.snapshot(now, color=color))
                    next_draw = now + period
                wake = next_draw
                if duration_s is not None:
                    wake = min(wake, start + duration_s)
            timeout_ms = max(0.0, wake - time.monotonic()) * 1000.0
            events = dict(poller.poll(timeout=min(timeout_ms, 1000.0 * period)))
            if sock in events:
                drain()
            if keys is not None and keys_fd in events:
                if keys.pressed():
                    return EXIT_OK
                if keys.eof:                             # stdin closed: stop polling it
                    poller.unregister(keys_fd)
                    keys.close()
                    keys = None
    except KeyboardInterrupt:
        return EXIT_OK
    except BrokenPipeError:
        return EXIT_OK
    finally:
        if keys is not None:
            keys.close()
        if live is not None:
            try:
                live.stop()                              # last frame stays, cursor shown again
            except (OSError, ValueError):
                pass
        sock.close()
        ctx.term()


# ----------------------------------------------------------------------------------------------
# command line: the options are defined here once; `maglevd watch` (maglevd.cli.main) adds them
# with add_arguments() and runs main_from_args(); `python -m maglevd.tools.watch` uses main()
# ----------------------------------------------------------------------------------------------

def _positive(text):
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _refresh_hz(text):
    v = _positive(text)
    if v > MAX_REFRESH_HZ:
        raise argparse.ArgumentTypeError(f"at most {MAX_REFRESH_HZ:g} Hz, got {text}")
    return v


def add_arguments(parser):
    """Add the watch's options (--telemetry, --duration, --once, --timeout, --refresh) to `parser`."""
    parser.add_argument("--telemetry", metavar="ENDPOINT",
                        help=f"telemetry endpoint to connect to (default: ask the daemon, else {DEFAULT_ENDPOINT})")
    parser.add_argument("--duration", type=_positive, help="exit after this many seconds")
    parser.add_argument("--once", action="store_true",
                        help="print one snapshot once a sample and a status arrived, then exit "
                             "(exit 1 if none within --timeout)")
    parser.add_argument("--timeout", type=_positive, default=ONCE_TIMEOUT_S,
                        help=f"--once gives up after this many seconds (default {ONCE_TIMEOUT_S:g})")
    parser.add_argument("--refresh", type=_refresh_hz, metavar="HZ",
                        help=f"redraw rate, at most {MAX_REFRESH_HZ:g} (default 10 on a terminal, 1 otherwise)")
    return parser


def main_from_args(args, endpoint=None, clamp_v=DEFAULT_CLAMP_V):
    """Run the watch with the options add_arguments() parsed; `endpoint` (e.g. the daemon's
    telemetry endpoint) is used when --telemetry was not given, then DEFAULT_ENDPOINT."""
    return run_watch(args.telemetry or endpoint or DEFAULT_ENDPOINT, duration_s=args.duration, once=args.once,
                     timeout_s=args.timeout, refresh_hz=args.refresh, clamp_v=clamp_v)


def main(argv=None):
    """`python -m maglevd.tools.watch`: the same options, without asking a daemon."""
    parser = add_arguments(argparse.ArgumentParser(prog="maglevd watch", description=__doc__.splitlines()[0]))
    return main_from_args(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
