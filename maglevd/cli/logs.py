"""Commands on recorded logs: replay (and --verify), report, plot, export, recover.

Like the daemon, which never overwrites a log, plot, export and recover refuse
an output file that exists unless --force is given.
"""
import math
import os
import sys

from maglevd.cli.common import EXIT_INTERRUPTED, fail, refuse_existing


def cmd_replay(args):
    from maglevd.log.reader import LogError
    refused = refuse_existing(args.plot, args.file, args.force) if args.plot else None
    if refused is not None:
        return refused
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
        return fail(e)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    return 0


def cmd_report(args):
    from maglevd.log.reader import LogError
    from maglevd.tools.report import analyse, format_text, report_json
    try:
        rep = analyse(args.file, truth=args.truth, steady_fraction=args.steady_fraction)
    except (LogError, ValueError) as e:
        return fail(e)
    print(report_json(rep) if args.json else format_text(rep))
    return 0


def cmd_plot(args):
    from maglevd.log.reader import LogError
    from maglevd.tools.plot import plot_log
    refused = refuse_existing(args.output, args.file, args.force)
    if refused is not None:
        return refused
    try:
        print(f"maglevd plot: {plot_log(args.file, args.output, truth=args.truth)}")
    except (LogError, ValueError) as e:
        return fail(e)
    return 0


def cmd_export(args):
    from maglevd.log.reader import LogError
    from maglevd.tools.export import export_log
    out = args.output or os.path.splitext(args.file)[0] + "." + args.format
    refused = refuse_existing(out, args.file, args.force)
    if refused is not None:
        return refused
    try:
        r = export_log(args.file, out, args.format)
    except (LogError, ValueError, RuntimeError) as e:
        return fail(e)
    print(f"maglevd export: {r['rows']} rows x {len(r['columns'])} columns -> {r['path']}")
    return 0


def cmd_recover(args):
    from maglevd.log.recover import RecoverError, recover_log
    refused = refuse_existing(args.output, args.file, args.force)
    if refused is not None:
        return refused
    try:
        r = recover_log(args.file, args.output)
    except RecoverError as e:
        return fail(e)
    state = "was complete" if r["complete"] else f"cut off ({r.get('stopped') or 'damaged'})"
    print(f"maglevd recover: {args.file} {state}: {r['samples']} samples in {r['chunks']} complete chunks -> "
          f"{args.output}; lost {r['lost_bytes']} bytes, about {r['estimated_lost_samples']} samples "
          "(at least: a block still in memory at the crash is not counted)")
    return 0


def register(sub):
    """Add this group's subcommands to the `maglevd` parser."""
    p = sub.add_parser("replay", help="publish a log on the telemetry as if live; --verify re-runs the controller")
    p.add_argument("file", help="MCAP log")
    p.add_argument("--speed", type=float, default=1.0, help="x real time; 0 = as fast as possible")
    p.add_argument("--topics", nargs="+", help="telemetry topics to publish (maglev/sample maglev/status)")
    p.add_argument("--endpoint", help="PUB endpoint (default: the log's telemetry.endpoint)")
    p.add_argument("--verify", action="store_true", help="re-run the controller on the logged ADC codes and "
                   "check the DAC codes are bit-identical")
    p.add_argument("--plot", metavar="OUT.png", help="write the plot instead of publishing")
    p.add_argument("--force", action="store_true", help="overwrite --plot's file if it exists")
    p.add_argument("--foxglove", type=int, metavar="PORT", help="also serve a Foxglove WebSocket on 127.0.0.1:PORT")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser("report", help="settling, overshoot, resolution, currents and bandwidth from a log")
    p.add_argument("file", help="MCAP log")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--truth", action="store_true", help="use the simulator's true pose (/sim/truth)")
    p.add_argument("--steady-fraction", type=float, default=0.25, help="last fraction of the run taken as steady state")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("plot", help="pose, currents, DAC volts and timing of a log, with the report's figures")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.add_argument("--truth", action="store_true", help="figures from the simulator's true pose")
    p.add_argument("--force", action="store_true", help="overwrite the output file if it exists")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("export", help="a log as a table: csv or parquet")
    p.add_argument("file")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv")
    p.add_argument("-o", "--output", help="default: the log's name with the format's extension")
    p.add_argument("--force", action="store_true", help="overwrite the output file if it exists")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("recover", help="rebuild a log cut off by a crash from its complete chunks")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--force", action="store_true", help="overwrite the output file if it exists")
    p.set_defaults(func=cmd_recover)
