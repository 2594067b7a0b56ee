"""`maglevd watch`: a live terminal view of the daemon's ZeroMQ telemetry.

Connects a SUB socket to the telemetry endpoint (default ``tcp://127.0.0.1:9872``), subscribes to
``maglev/`` and decodes the multipart ``[topic, msgpack payload]`` messages published by
``maglevd.net.telemetry`` (or by a log replay):

- ``maglev/sample`` (decimated, ~1 kHz): pose, ref, error, coil currents/commands, DAC volts, timing;
- ``maglev/status`` (2 Hz): state, controller, loop rate, counters and lateness/exec percentiles.

On a terminal the view is redrawn in place (plain ANSI escapes, no curses) at <= 10 Hz; when the
output is not a terminal one plain-text snapshot line is printed per redraw (1 Hz by default).
The rendering is the pure function :func:`render`, so it can be tested without sockets.
"""
import argparse
import collections
import math
import os
import re
import shutil
import sys
import time

DEFAULT_ENDPOINT = "tcp://127.0.0.1:9872"
TOPIC_PREFIX = b"maglev/"
TOPIC_SAMPLE = b"maglev/sample"
TOPIC_STATUS = b"maglev/status"

DOFS = ("X", "theta", "Z", "phi", "psi")
LINEAR_DOFS = frozenset(("X", "Z"))
COILS = ("I1", "I2", "IA", "IC", "ID")

DAC_CLAMP_V = 9.0
CLAMP_FRACTION = 0.999            # |V| >= 0.999 * 9 V counts as "at the clamp"
ERROR_FULL_SCALE_UM = 10.0        # error bar full scale, linear DOFs (µm)
ERROR_FULL_SCALE_URAD = 100.0     # error bar full scale, angular DOFs (µrad)

STALE_S = 2.0                     # "no telemetry" after this long without a message
ONCE_TIMEOUT_S = 5.0              # once=True gives up after this long
MAX_REFRESH_HZ = 10.0
RATE_WINDOW_S = 1.0               # samples/s measured over this sliding window
MAX_DRAIN_PER_TICK = 20000        # messages handled between two redraw checks

EXIT_OK = 0
EXIT_NO_TELEMETRY = 1
EXIT_BAD_INPUT = 2

# ANSI escapes (only ever written to a terminal)
CSI = "\x1b["
HIDE_CURSOR = CSI + "?25l"
SHOW_CURSOR = CSI + "?25h"
CLEAR_SCREEN = CSI + "2J"
HOME = CSI + "H"
CLEAR_EOL = CSI + "K"
CLEAR_BELOW = CSI + "J"
RESET = CSI + "0m"
BOLD = CSI + "1m"
DIM = CSI + "2m"
RED = CSI + "31m"
GREEN = CSI + "32m"
YELLOW = CSI + "33m"
CYAN = CSI + "36m"
INVERSE = CSI + "7m"
_ANSI_RE = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")

_STATE_COLOUR = {"running": GREEN, "armed": CYAN, "idle": CYAN, "stopping": YELLOW, "stopped": YELLOW,
                 "fault": RED + BOLD}


# ----------------------------------------------------------------------------------------------
# receive-side bookkeeping
# ----------------------------------------------------------------------------------------------

class WatchState:
    """What the watcher knows: the last sample and status, counters, the receive rate."""

    def __init__(self, endpoint, now):
        self.endpoint = endpoint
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


def _clamped(v):
    v = _f(v)
    return v is not None and abs(v) >= CLAMP_FRACTION * DAC_CLAMP_V


def _visible_len(s):
    return len(_ANSI_RE.sub("", s))


def _fit(line, width):
    """Cut a line to `width` visible characters, keeping (and closing) ANSI escapes."""
    if width <= 0 or _visible_len(line) <= width:
        return line
    out, n, i = [], 0, 0
    while i < len(line) and n < width:
        m = _ANSI_RE.match(line, i)
        if m:
            out.append(m.group())
            i = m.end()
            continue
        out.append(line[i])
        n += 1
        i += 1
    s = "".join(out)
    return s + RESET if "\x1b" in s else s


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

    tty=True: a multi-line frame (with colour unless snapshot["color"] is False), every line cut
    to `width` visible characters; the caller positions the cursor. tty=False: exactly one
    plain-text line without escape codes (`width` is ignored so log lines stay complete).
    """
    if tty:
        return _render_frame(snapshot, width, bool(snapshot.get("color", True)))
    return _render_line(snapshot)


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
        f"{d}={_num(_scaled(_get(sample, 'pose', d)), '+.3f')}" for d in DOFS))
    parts.append("err " + " ".join(f"{d}={_num(_scaled(_get(sample, 'error', d)), '+.3f')}" for d in DOFS))
    parts.append("i[A] " + " ".join(f"{c}={_num(_get(sample, 'i', c), '+.3f')}" for c in COILS))
    parts.append("i_cmd[A] " + " ".join(f"{c}={_num(_get(sample, 'i_cmd', c), '+.3f')}" for c in COILS))
    parts.append("dac[V] " + " ".join(f"{c}={_num(_get(sample, 'dac_v', c), '+.2f')}" for c in COILS))
    clamped = [c for c in COILS if _clamped(_get(sample, "dac_v", c))]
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


def _scaled(x):
    v = _f(x)
    return None if v is None else v * 1e6       # m -> µm, rad -> µrad


def _render_frame(snap, width, color):
    def c(code, text):
        return f"{code}{text}{RESET}" if color else text

    width = int(width) if width and width > 0 else 80
    sample, status = snap.get("sample"), snap.get("status")
    endpoint = snap.get("endpoint", "?")
    lines = []
    title = f"maglevd watch  {endpoint}"
    clock = _clock(snap.get("wall_time"))
    pad = max(1, width - len(title) - len(clock))
    lines.append(c(BOLD, title) + " " * pad + clock)

    if _is_stale(snap):
        lines.append(c(INVERSE + YELLOW, f" {_no_telemetry_text(snap)} "))
    elif sample is None and status is None:
        lines.append(c(DIM, f"waiting for telemetry from {endpoint} ..."))
    if sample is None and status is None:
        return "\n".join(_fit(line, width) for line in lines)

    state = _get(status, "state")
    state_txt = str(state).upper() if state else "?"
    state_col = _STATE_COLOUR.get(str(state), "")
    status_note = ""
    status_age = _f(snap.get("status_age_s"))
    if status is None:
        status_note = "  " + c(YELLOW, "(no maglev/status yet)")
    elif status_age is not None and status_age >= STALE_S:
        status_note = "  " + c(YELLOW, f"(status {status_age:.1f} s old)")
    lines.append(f"state {c(state_col, state_txt) if state_col else state_txt}"
                 f"   controller {_get(status, 'controller') or '?'}"
                 f"   rate {_num(_get(status, 'rate_hz'), '.0f')} Hz"
                 f"   cycles {_int(_get(status, 'cycles'))}" + status_note)
    sample_note = ""
    if sample is None:
        sample_note = "  " + c(YELLOW, "(no maglev/sample yet)")
    lines.append(f"rx {_num(snap.get('rx_rate_hz'), '.1f')} samples/s"
                 f"   seq {_int(_get(sample, 'seq'))}"
                 f"   t {_num(_get(sample, 'timestamp'), '.3f')} s" + sample_note)
    lines.append("")

    # pose / error
    col = 15
    columns = ("pose", "ref", "error") if width >= 80 else ("pose", "error")   # narrow: drop ref
    fixed = 6 + len(columns) * col + 2
    bw = _odd_down(max(11, min(41, width - fixed - 2)))
    lines.append(c(BOLD, f"{'DOF':<6}" + "".join(f"{k:>{col}}" for k in columns) + "  "
                         f"error (±{ERROR_FULL_SCALE_UM:g} µm | ±{ERROR_FULL_SCALE_URAD:g} µrad)"))
    for d in DOFS:
        unit = "µm  " if d in LINEAR_DOFS else "µrad"
        fs = ERROR_FULL_SCALE_UM if d in LINEAR_DOFS else ERROR_FULL_SCALE_URAD
        vals = [_scaled(_get(sample, k, d)) for k in columns]
        cells = "".join(f"{_num(v, '+10.3f', missing='-'):>10} {unit}" for v in vals)
        bar = _bar(vals[-1], fs, bw)
        if vals[-1] is not None and abs(vals[-1]) > fs:
            bar = c(YELLOW, bar)
        lines.append(f"{d:<6}{cells}  {bar}")
    lines.append("")

    # coils
    fixed = 6 + 9 + 11 + 9 + 2
    bw = _odd_down(max(11, min(41, width - fixed - 2 - 8)))
    lines.append(c(BOLD, f"{'coil':<6}{'i (A)':>9}{'i_cmd (A)':>11}{'dac (V)':>9}  "
                         f"dac (±{DAC_CLAMP_V:g} V clamp)"))
    for coil in COILS:
        i = _get(sample, "i", coil)
        icmd = _get(sample, "i_cmd", coil)
        v = _get(sample, "dac_v", coil)
        row = (f"{coil:<6}{_num(i, '+9.3f'):>9}{_num(icmd, '+11.3f'):>11}{_num(v, '+9.2f'):>9}  "
               f"{_bar(v, DAC_CLAMP_V, bw)}")
        if _clamped(v):
            row += " " + c(RED + BOLD, "CLAMP" + ("+" if _f(v) > 0 else "-"))
        lines.append(row)
    lines.append("")

    # timing
    lines.append(c(BOLD, "timing (µs)")
                 + f"   last sample: lateness {_num(_get(sample, 'timing', 'lateness_us'), '.1f')}"
                 f"  exec {_num(_get(sample, 'timing', 'exec_us'), '.1f')}")
    lines.append(f"  lateness  {_percentiles(_get(status, 'lateness_us'))}")
    lines.append(f"  exec      {_percentiles(_get(status, 'exec_us'))}")

    def counter(label, value):
        txt = f"{label} {_int(value)}"
        return c(RED, txt) if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0 else txt
    lines.append("  " + "   ".join([
        counter("overruns", _get(status, "overruns")),
        counter("dropped log", _get(status, "dropped_log")),
        counter("dropped telemetry", _get(status, "dropped_telemetry")),
        counter("rx gaps", snap.get("seq_gaps")),
        counter("bad msgs", snap.get("bad")),
    ]))
    return "\n".join(_fit(line, width) for line in lines)


# ----------------------------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------------------------

def _isatty(stream):
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _width(tty):
    if not tty:
        return 0
    return shutil.get_terminal_size((100, 24)).columns


def run_watch(endpoint: str = DEFAULT_ENDPOINT, duration_s: float | None = None, once: bool = False,
              stream=sys.stdout, *, timeout_s: float = ONCE_TIMEOUT_S, refresh_hz: float | None = None) -> int:
    """Watch the telemetry at `endpoint`; returns an exit code.

    duration_s: stop (exit 0) after this many seconds; None runs until Ctrl-C (exit 0).
    once: print one snapshot as soon as a maglev/sample and a maglev/status have arrived and
    return 0, or after `timeout_s` return 1 (printing what there is, or the no-telemetry line).
    refresh_hz: redraw rate, capped at 10 Hz; default 10 Hz on a terminal, 1 Hz otherwise.
    """
    import zmq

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
    state = WatchState(endpoint, start)
    live = tty and not once                  # redraw in place
    cursor_hidden = False

    def write(text):
        stream.write(text)
        stream.flush()

    def draw(snapshot):
        if live:
            width = _width(True)
            frame = render(snapshot, width, True)
            write(HOME + frame.replace("\n", CLEAR_EOL + "\n") + CLEAR_EOL + CLEAR_BELOW)
        else:
            write(render(snapshot, _width(tty), tty) + "\n")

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
        if live:
            write(HIDE_CURSOR + CLEAR_SCREEN + HOME)
            cursor_hidden = True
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
            if poller.poll(timeout=min(timeout_ms, 1000.0 * period)):
                drain()
    except KeyboardInterrupt:
        return EXIT_OK
    except BrokenPipeError:
        cursor_hidden = False                # nobody left to show the cursor to
        return EXIT_OK
    finally:
        if cursor_hidden:
            try:
                stream.write(SHOW_CURSOR + "\n")
                stream.flush()
            except (OSError, ValueError):
                pass
        sock.close()
        ctx.term()


# ----------------------------------------------------------------------------------------------
# command line (`maglevd watch` is wired in maglevd.cli.main; `python -m maglevd.tools.watch` works too)
# ----------------------------------------------------------------------------------------------

def _positive(text):
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def add_arguments(parser):
    parser.add_argument("--endpoint", default=DEFAULT_ENDPOINT,
                        help=f"telemetry PUB endpoint to connect to (default {DEFAULT_ENDPOINT})")
    parser.add_argument("--duration", type=_positive, help="exit after this many seconds")
    parser.add_argument("--once", action="store_true",
                        help="print one snapshot once a sample and a status arrived, then exit "
                             "(exit 1 if none within --timeout)")
    parser.add_argument("--timeout", type=_positive, default=ONCE_TIMEOUT_S,
                        help=f"--once gives up after this many seconds (default {ONCE_TIMEOUT_S:g})")
    parser.add_argument("--refresh", type=_positive, metavar="HZ",
                        help="redraw rate, at most 10 (default 10 on a terminal, 1 otherwise)")
    return parser


def cmd_watch(args):
    return run_watch(args.endpoint, duration_s=args.duration, once=args.once,
                     timeout_s=args.timeout, refresh_hz=args.refresh)


def main(argv=None):
    parser = add_arguments(argparse.ArgumentParser(prog="maglevd watch", description=__doc__.splitlines()[0]))
    return cmd_watch(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
