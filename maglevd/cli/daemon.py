"""The daemon's commands: run (foreground, for systemd), start, stop, status, gains, switch, reset, watch."""
import math
import os
import sys

from maglevd.cli.common import (
    EXIT_BAD_INPUT,
    add_client_options,
    ask,
    check_output_path,
    command,
    fail,
    runtime,
)
from maglevd.config.loader import ConfigError, load


def _default_log_path():
    import time
    return time.strftime("maglevd-%Y%m%d-%H%M%S.mcap")


def _format_status(st):
    lat, exe = st["lateness_us"], st["exec_us"]
    fault = st.get("fault")
    cause = f" (fault: {fault['cause']}, channel {fault['channel']}, sample {fault['sample']})" if fault else ""
    lines = [f"state       {st['state']}{cause}   pid {st['pid']}",
             f"loop        {st['rate_hz']:.0f} Hz, {st['cycles']} cycles, {st['overruns']} overruns, "
             f"{st['skipped']} skipped",
             f"lateness    p50 {lat['p50']:.1f}  p99 {lat['p99']:.1f}  p99.9 {lat['p999']:.1f}  max {lat['max']:.1f} us",
             f"execution   p50 {exe['p50']:.1f}  p99 {exe['p99']:.1f}  p99.9 {exe['p999']:.1f}  max {exe['max']:.1f} us",
             f"log         {st['samples_logged']} samples, {st['dropped_log']} dropped -> {', '.join(st['log_files'])}",
             f"telemetry   {st['telemetry_endpoint']} ({st['dropped_telemetry']} dropped)",
             f"control     {st['control_endpoint']}",
             f"controller  {st['controller']}",
             "realtime    " + ", ".join(f"{k}: {v}" for k, v in st["realtime"].items())]
    return "\n".join(lines)


def _flatten(prefix, node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = node


def cmd_run(args):
    try:
        config = load(args.config, args.set or [])
        log = args.log or _default_log_path()
        check_output_path(log, "--log")
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise ConfigError(f"--duration: must be a positive number of seconds, got {args.duration}")
    except ConfigError as e:
        return fail(e)
    from maglevd.daemon.lifecycle import Daemon
    from maglevd.daemon.runtime_dir import AlreadyRunning
    from maglevd.net.bind_check import EndpointBusy
    from hal.comedi_lib import ComediError
    try:
        daemon = Daemon(config, os.path.abspath(log), config_source=os.path.abspath(args.config),
                        duration_s=args.duration)
    except (ValueError, PermissionError) as e:
        return fail(e)
    try:
        code = daemon.run(on_ready=lambda d: print(f"maglevd: running, pid {d.pid}, control {d.control_endpoint}, "
                                                   f"log {d.drain.files[-1]}", file=sys.stderr, flush=True))
    except AlreadyRunning as e:
        print(f"maglevd: {e}", file=sys.stderr)
        return 1
    except (EndpointBusy, ComediError) as e:
        return fail(e)
    fault = daemon.final_fault
    how = f"on a fault: {fault['cause']} ({fault['what']})" if fault else (daemon.stop_reason or "done")
    print(f"maglevd: stopped {how}, log {', '.join(daemon.drain.files)}", file=sys.stderr)
    return code


def cmd_start(args):
    import subprocess
    import time
    rdir, endpoint = runtime(args)
    from maglevd.net.control_client import DaemonUnreachable, request
    try:
        reply = request(endpoint, {"cmd": "ping"}, 1.0)
        print(f"maglevd: already running (pid {reply.get('pid')}) at {endpoint}", file=sys.stderr)
        return 1
    except DaemonUnreachable:
        pass
    try:
        load(args.config, args.set or [])          # refuse a bad config here, not in the background
        check_output_path(args.log or _default_log_path(), "--log")
    except ConfigError as e:
        return fail(e)
    from maglevd.daemon import runtime_dir
    runtime_dir.ensure_private(rdir)
    out = open(os.path.join(rdir, "daemon.log"), "ab")
    argv = [sys.executable, "-m", "maglevd.cli", "run", "--config", os.path.abspath(args.config),
            "--log", os.path.abspath(args.log or _default_log_path())]
    for s in args.set or []:
        argv += ["--set", s]
    env = dict(os.environ, MAGLEVD_RUNTIME_DIR=rdir)
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=out, start_new_session=True, env=env)
    deadline = time.monotonic() + args.timeout
    last_error = None
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            print(f"maglevd: the daemon exited with status {proc.returncode}:\n{_tail(out.name)}\n"
                  f"(all of it in {out.name})", file=sys.stderr)
            return EXIT_BAD_INPUT if proc.returncode == EXIT_BAD_INPUT else 1
        try:
            reply = request(endpoint, {"cmd": "status"}, 0.5)
            st = reply.get("status") or {}
            if not reply.get("ok"):
                last_error = reply.get("error")
            if st.get("state") in ("running", "armed", "fault"):
                log = (st.get("log_files") or ["?"])[-1]
                print(f"maglevd: started, pid {proc.pid}, state {st['state']}, control {endpoint}, log {log}")
                return 0
        except DaemonUnreachable:
            time.sleep(0.2)
    _stop_process_group(proc)
    print(f"maglevd: the daemon did not arm within {args.timeout:.0f} s ({last_error or 'no answer'}); "
          f"stopped it (pid {proc.pid}):\n{_tail(out.name)}\n(all of it in {out.name})", file=sys.stderr)
    return 1


def _tail(path, lines=8):
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-lines:]).rstrip() or "(it printed nothing)"
    except OSError:
        return "(no output)"


def _stop_process_group(proc, grace_s=5.0):
    """SIGTERM to what `start` spawned (its own session), SIGKILL after grace_s:
    a daemon that did not arm must not be left behind."""
    import signal
    import subprocess
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def cmd_stop(args):
    import time
    reply = ask(args, {"cmd": "status"})
    if reply is None:
        return 1
    pid = reply["status"]["pid"]
    ask(args, {"cmd": "stop"})
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            print(f"maglevd: stopped (pid {pid})")
            return 0
        time.sleep(0.1)
    print(f"maglevd: pid {pid} still running after {args.timeout:.0f} s", file=sys.stderr)
    return 1


def cmd_status(args):
    import json
    reply = ask(args, {"cmd": "status"})
    if reply is None:
        return 1
    print(json.dumps(reply["status"], indent=1, default=str) if args.json else _format_status(reply["status"]))
    return 0


def cmd_gains(args):
    from maglevd.config.loader import parse_override, read_yaml
    values = {}
    try:
        if args.action == "set":
            if not args.items:
                raise ConfigError("gains set: give KEY=VALUE ...")
            for item in args.items:
                key, value = parse_override(item)
                values[key] = value
        else:
            if len(args.items) != 1:
                raise ConfigError("gains load: give one YAML file")
            try:
                with open(args.items[0], encoding="utf-8") as f:
                    doc = read_yaml(f.read())
            except OSError as e:
                raise ConfigError(f"{args.items[0]}: cannot read ({e.strerror})") from None
            if not isinstance(doc, dict) or not isinstance(doc.get("controller"), dict):
                raise ConfigError(f"{args.items[0]}: expected a 'controller:' section")
            _flatten("", {"controller": doc["controller"]}, values)
            values.pop("controller.type", None)
            values.pop("controller.partition", None)
    except ConfigError as e:
        return fail(e)
    reply, code = command(args, {"cmd": "set_gains", "values": values})
    if reply is None:
        return code
    print(f"maglevd: gains applied at sample {reply['applied_at_sample']}")
    return 0


def cmd_switch(args):
    reply, code = command(args, {"cmd": "switch", "controller": args.name})
    if reply is None:
        return code
    print(f"maglevd: controller {reply['controller']} from sample {reply['applied_at_sample']}")
    return 0


def cmd_reset(args):
    reply = ask(args, {"cmd": "reset"})
    if reply is None:
        return 1
    if not reply.get("ok"):
        print(f"maglevd: reset refused: {reply.get('error')}", file=sys.stderr)
        return 1
    print(f"maglevd: {reply.get('detail') or 'fault cleared at sample ' + str(reply['applied_at_sample'])}")
    return 0


def cmd_watch(args):
    """The watch's own options (maglevd.tools.watch.add_arguments); the endpoint and
    the DAC clamp come from the running daemon unless --telemetry names one."""
    from maglevd.tools.watch import DEFAULT_CLAMP_V, main_from_args
    endpoint, clamp_v = None, DEFAULT_CLAMP_V
    if args.telemetry is None:
        status = (ask(args, {"cmd": "status"}, 1.0) or {}).get("status") or {}
        endpoint = status.get("telemetry_endpoint")
        clamp_v = ((status.get("gains") or {}).get("current_loop") or {}).get("clamp_v", DEFAULT_CLAMP_V)
    return main_from_args(args, endpoint, clamp_v=clamp_v)


def register(sub):
    """Add this group's subcommands to the `maglevd` parser."""
    p = sub.add_parser("run", help="run the real-time daemon in the foreground (for systemd)")
    p.add_argument("--config", required=True)
    p.add_argument("--log", help="MCAP log file (default maglevd-<date>-<time>.mcap)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(func=cmd_run)
    p = add_client_options(sub.add_parser("start", help="start the daemon in the background; returns once the loop is armed"))
    p.add_argument("--config", required=True)
    p.add_argument("--log")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the loop to arm")
    p.set_defaults(func=cmd_start)
    p = add_client_options(sub.add_parser("stop", help="safe output, finish the log, exit"))
    p.add_argument("--timeout", type=float, default=30.0)
    p.set_defaults(func=cmd_stop)
    p = add_client_options(sub.add_parser("status", help="state, timing, counters, controller, endpoints"))
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_status)
    p = add_client_options(sub.add_parser("gains", help="change gains live: gains set KEY=VALUE ... | gains load FILE.yaml"))
    p.add_argument("action", choices=("set", "load"))
    p.add_argument("items", nargs="*")
    p.set_defaults(func=cmd_gains)
    p = add_client_options(sub.add_parser("switch", help="switch the controller (bumpless): a name or alias of maglevd/controllers/table.py"))
    p.add_argument("name")
    p.set_defaults(func=cmd_switch)
    p = add_client_options(sub.add_parser("reset", help="re-arm after a fault, once its cause is gone"))
    p.set_defaults(func=cmd_reset)
    from maglevd.tools.watch import add_arguments as add_watch_arguments
    p = add_client_options(sub.add_parser("watch", help="live terminal view of the telemetry (q quits)"))
    add_watch_arguments(p)       # --telemetry --duration --once --timeout --refresh
    p.set_defaults(func=cmd_watch)
