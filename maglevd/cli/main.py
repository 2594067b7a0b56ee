"""The `maglevd` command line."""
import argparse
import math
import os
import signal
import sys

from maglevd.config.loader import ConfigError, load

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _fail(message):
    print(f"maglevd: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _check_output_path(path, option="--out"):
    from maglevd.tools.output_path import check_output_path
    try:
        check_output_path(path)
    except ValueError as e:
        raise ConfigError(f"{option} {e}") from None


def _interrupt_on_sigterm():
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def cmd_sim(args):
    overrides = list(args.set or [])
    if args.controller is not None:
        overrides.append(f"controller.type={args.controller}")
    if args.seed is not None:
        overrides.append(f"sim.seed={args.seed}")
    try:
        config = load(args.config, overrides)
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ConfigError(f"--duration: must be a positive number of seconds, got {args.duration}")
        _check_output_path(args.out)
    except ConfigError as e:
        return _fail(e)
    from maglevd.tools.offline_sim import run_sim   # numba import only once the input is known good
    _interrupt_on_sigterm()
    result = run_sim(config, args.duration, args.out, progress=not args.quiet)
    speed = result.sim_seconds / result.wall_seconds if result.wall_seconds > 0 else float("inf")
    state = "interrupted" if result.interrupted else "done"
    print(f"maglevd sim: {state}: {result.samples} samples ({result.sim_seconds:.3f} s simulated) "
          f"in {result.wall_seconds:.2f} s wall, {speed:.1f}x real time -> {result.path}", file=sys.stderr)
    return EXIT_INTERRUPTED if result.interrupted else 0


def cmd_config(args):
    import yaml
    try:
        config = load(args.config, args.set or [])
    except ConfigError as e:
        return _fail(e)
    sys.stdout.write(yaml.safe_dump(config, sort_keys=False))
    return 0


def _runtime(args):
    from maglevd.daemon import runtime_dir
    rdir = runtime_dir.resolve(getattr(args, "runtime_dir", None))
    return rdir, args.endpoint or runtime_dir.control_endpoint(rdir)


def _ask(args, message, timeout_s=5.0):
    from maglevd.net.control_client import DaemonUnreachable, request
    _, endpoint = _runtime(args)
    try:
        return request(endpoint, message, timeout_s)
    except DaemonUnreachable as e:
        print(f"maglevd: {e} (is it running?)", file=sys.stderr)
        return None


def _command(args, message):
    """(reply, None) for an accepted request, or (None, exit status): 1 when no
    daemon answers, 2 when it refused (its error printed)."""
    reply = _ask(args, message)
    if reply is None:
        return None, 1
    if not reply.get("ok"):
        return None, _fail(reply.get("error"))
    return reply, None


def _default_log_path():
    import time
    return time.strftime("maglevd-%Y%m%d-%H%M%S.mcap")


def cmd_run(args):
    try:
        config = load(args.config, args.set or [])
        log = args.log or _default_log_path()
        _check_output_path(log, "--log")
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise ConfigError(f"--duration: must be a positive number of seconds, got {args.duration}")
    except ConfigError as e:
        return _fail(e)
    from maglevd.daemon.lifecycle import Daemon
    from maglevd.daemon.runtime_dir import AlreadyRunning
    try:
        daemon = Daemon(config, os.path.abspath(log), config_source=os.path.abspath(args.config),
                        duration_s=args.duration)
    except (ValueError, PermissionError) as e:
        return _fail(e)
    try:
        code = daemon.run(on_ready=lambda d: print(f"maglevd: running, pid {d.pid}, control {d.control_endpoint}, "
                                                   f"log {log}", file=sys.stderr, flush=True))
    except AlreadyRunning as e:
        print(f"maglevd: {e}", file=sys.stderr)
        return 1
    print(f"maglevd: stopped ({daemon.stop_reason or 'done'}), log {', '.join(daemon.drain.files)}",
          file=sys.stderr)
    return code


def cmd_start(args):
    import subprocess
    import time
    rdir, endpoint = _runtime(args)
    from maglevd.net.control_client import DaemonUnreachable, request
    try:
        reply = request(endpoint, {"cmd": "ping"}, 1.0)
        print(f"maglevd: already running (pid {reply.get('pid')}) at {endpoint}", file=sys.stderr)
        return 1
    except DaemonUnreachable:
        pass
    try:
        load(args.config, args.set or [])          # refuse a bad config here, not in the background
        _check_output_path(args.log or _default_log_path(), "--log")
    except ConfigError as e:
        return _fail(e)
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
            print(f"maglevd: the daemon exited with status {proc.returncode}; see {out.name}", file=sys.stderr)
            return 1
        try:
            reply = request(endpoint, {"cmd": "status"}, 0.5)
            st = reply.get("status") or {}
            if not reply.get("ok"):
                last_error = reply.get("error")
            if st.get("state") in ("running", "armed"):
                print(f"maglevd: started, pid {proc.pid}, state {st['state']}, control {endpoint}")
                return 0
        except DaemonUnreachable:
            time.sleep(0.2)
    print(f"maglevd: the daemon did not arm within {args.timeout:.0f} s ({last_error or 'no answer'}); "
          f"see {out.name}", file=sys.stderr)
    return 1


def cmd_stop(args):
    import time
    reply = _ask(args, {"cmd": "status"})
    if reply is None:
        return 1
    pid = reply["status"]["pid"]
    _ask(args, {"cmd": "stop"})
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


def cmd_status(args):
    import json
    reply = _ask(args, {"cmd": "status"})
    if reply is None:
        return 1
    print(json.dumps(reply["status"], indent=1, default=str) if args.json else _format_status(reply["status"]))
    return 0


def _flatten(prefix, node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = node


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
        return _fail(e)
    reply, code = _command(args, {"cmd": "set_gains", "values": values})
    if reply is None:
        return code
    print(f"maglevd: gains applied at sample {reply['applied_at_sample']}")
    return 0


def cmd_switch(args):
    reply, code = _command(args, {"cmd": "switch", "controller": args.name})
    if reply is None:
        return code
    print(f"maglevd: controller {reply['controller']} from sample {reply['applied_at_sample']}")
    return 0


def cmd_reset(args):
    reply = _ask(args, {"cmd": "reset"})
    if reply is None:
        return 1
    if not reply.get("ok"):
        print(f"maglevd: reset refused: {reply.get('error')}", file=sys.stderr)
        return 1
    print(f"maglevd: {reply.get('detail') or 'fault cleared at sample ' + str(reply['applied_at_sample'])}")
    return 0


def cmd_recover(args):
    from maglevd.log.recover import RecoverError, recover_log
    try:
        r = recover_log(args.file, args.output)
    except RecoverError as e:
        return _fail(e)
    state = "was complete" if r["complete"] else f"cut off ({r.get('stopped') or 'damaged'})"
    print(f"maglevd recover: {args.file} {state}: {r['samples']} samples in {r['chunks']} complete chunks -> "
          f"{args.output}; lost {r['lost_bytes']} bytes, about {r['estimated_lost_samples']} samples "
          "(at least: a block still in memory at the crash is not counted)")
    return 0


def cmd_plot(args):
    from maglevd.log.reader import LogError
    from maglevd.tools.plot import plot_log
    try:
        print(f"maglevd plot: {plot_log(args.file, args.output, truth=args.truth)}")
    except (LogError, ValueError) as e:
        return _fail(e)
    return 0


def cmd_export(args):
    from maglevd.tools.export import export_log
    from maglevd.log.reader import LogError
    out = args.output or os.path.splitext(args.file)[0] + "." + args.format
    try:
        r = export_log(args.file, out, args.format)
    except (LogError, ValueError, RuntimeError) as e:
        return _fail(e)
    print(f"maglevd export: {r['rows']} rows x {len(r['columns'])} columns -> {r['path']}")
    return 0


def cmd_watch(args):
    from maglevd.tools.watch import run_watch
    endpoint = args.telemetry
    if endpoint is None:
        reply = _ask(args, {"cmd": "status"}, 1.0)
        endpoint = (reply or {}).get("status", {}).get("telemetry_endpoint") or "tcp://127.0.0.1:9872"
    return run_watch(endpoint, duration_s=args.duration, once=args.once)


def cmd_replay(args):
    from maglevd.log.reader import LogError
    try:
        if args.verify:
            from maglevd.tools.verify import verify_log
            res = verify_log(args.file)
            rate = res.samples_checked / res.seconds if res.seconds else 0
            print(f"maglevd verify: {'PASS' if res.ok else 'FAIL'}: {res.message}"
                  + (f" ({rate:,.0f} samples/s)" if res.ok else ""))
            if not res.ok:
                return 1
        if args.plot:
            from maglevd.tools.plot import plot_log
            print(f"maglevd plot: {plot_log(args.file, args.plot)}")
        if not args.verify and not args.plot:
            from maglevd.tools.replay import TOPICS, replay_log
            topics = tuple(args.topics) if args.topics else TOPICS
            unknown = set(topics) - set(TOPICS)
            if unknown:
                raise ValueError(f"--topics: unknown {sorted(unknown)}; expected {', '.join(TOPICS)}")
            if not (math.isfinite(args.speed) and args.speed >= 0):
                raise ValueError(f"--speed: must be >= 0, got {args.speed}")
            r = replay_log(args.file, speed=args.speed, topics=topics, endpoint=args.endpoint,
                           progress=not args.quiet, foxglove_port=args.foxglove)
            print(f"maglevd replay: {r['published']} of {r['samples']} samples published in {r['seconds']:.2f} s "
                  f"({r['samples'] / r['seconds']:,.0f} log samples/s)", file=sys.stderr)
    except (LogError, ValueError) as e:
        return _fail(e)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    return 0


def cmd_report(args):
    from maglevd.log.reader import LogError
    from maglevd.tools.report import analyse, format_text, report_json
    try:
        rep = analyse(args.file, truth=args.truth, steady_fraction=args.steady_fraction)
    except (LogError, ValueError) as e:
        return _fail(e)
    print(report_json(rep) if args.json else format_text(rep))
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="maglevd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("sim", help="run the loop against the simulated stage, in lockstep, logging every sample to MCAP")
    p.add_argument("--config", required=True, help="YAML configuration file")
    p.add_argument("--duration", type=float, required=True, help="simulated seconds")
    p.add_argument("--out", required=True, help="output MCAP file")
    p.add_argument("--controller", help="controller.type (none, ...)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
    p.add_argument("--seed", type=int, help="sim.seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sim)
    def client(p):
        p.add_argument("--runtime-dir", help="the daemon's runtime directory (default as the daemon resolves it)")
        p.add_argument("--endpoint", help="control endpoint (default ipc://<runtime-dir>/control.sock)")
        return p

    p = sub.add_parser("run", help="run the real-time daemon in the foreground (for systemd)")
    p.add_argument("--config", required=True)
    p.add_argument("--log", help="MCAP log file (default maglevd-<date>-<time>.mcap)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(func=cmd_run)
    p = client(sub.add_parser("start", help="start the daemon in the background; returns once the loop is armed"))
    p.add_argument("--config", required=True)
    p.add_argument("--log")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the loop to arm")
    p.set_defaults(func=cmd_start)
    p = client(sub.add_parser("stop", help="safe output, finish the log, exit"))
    p.add_argument("--timeout", type=float, default=30.0)
    p.set_defaults(func=cmd_stop)
    p = client(sub.add_parser("status", help="state, timing, counters, controller, endpoints"))
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_status)
    p = client(sub.add_parser("gains", help="change gains live: gains set KEY=VALUE ... | gains load FILE.yaml"))
    p.add_argument("action", choices=("set", "load"))
    p.add_argument("items", nargs="*")
    p.set_defaults(func=cmd_gains)
    p = client(sub.add_parser("switch", help="switch the controller (bumpless): none, pid, pid_naive, adaptive"))
    p.add_argument("name")
    p.set_defaults(func=cmd_switch)
    p = client(sub.add_parser("reset", help="re-arm after a fault, once its cause is gone"))
    p.set_defaults(func=cmd_reset)
    p = sub.add_parser("recover", help="rebuild a log cut off by a crash from its complete chunks")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser("plot", help="pose, currents, DAC volts and timing of a log, with the report's figures")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.add_argument("--truth", action="store_true", help="figures from the simulator's true pose")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("export", help="a log as a table: csv or parquet")
    p.add_argument("file")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv")
    p.add_argument("-o", "--output", help="default: the log's name with the format's extension")
    p.set_defaults(func=cmd_export)
    p = client(sub.add_parser("watch", help="live terminal view of the telemetry"))
    p.add_argument("--telemetry", help="telemetry endpoint (default: ask the daemon)")
    p.add_argument("--duration", type=float)
    p.add_argument("--once", action="store_true", help="print one snapshot and exit")
    p.set_defaults(func=cmd_watch)
    p = sub.add_parser("replay", help="publish a log on the telemetry as if live; --verify re-runs the controller")
    p.add_argument("file", help="MCAP log")
    p.add_argument("--speed", type=float, default=1.0, help="x real time; 0 = as fast as possible")
    p.add_argument("--topics", nargs="+", help="telemetry topics to publish (maglev/sample maglev/status)")
    p.add_argument("--endpoint", help="PUB endpoint (default: the log's telemetry.endpoint)")
    p.add_argument("--verify", action="store_true", help="re-run the controller on the logged ADC codes and "
                   "check the DAC codes are bit-identical")
    p.add_argument("--plot", metavar="OUT.png", help="write the plot instead of publishing")
    p.add_argument("--foxglove", type=int, metavar="PORT", help="also serve a Foxglove WebSocket on 127.0.0.1:PORT")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser("report", help="settling, overshoot, resolution, currents and bandwidth from a log")
    p.add_argument("file", help="MCAP log")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--truth", action="store_true", help="use the simulator's true pose (/sim/truth)")
    p.add_argument("--steady-fraction", type=float, default=0.25, help="last fraction of the run taken as steady state")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("config", help="print the effective configuration (defaults + file + --set), validated")
    p.add_argument("--config", required=True)
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.set_defaults(func=cmd_config)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
