"""The `maglevd` command line."""
import argparse
import math
import os
import signal
import sys

from maglevd.config import ConfigError, load

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _fail(message):
    print(f"maglevd: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _check_output_path(path):
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise ConfigError(f"--out {path}: is a directory")
    if not os.path.isdir(directory):
        raise ConfigError(f"--out {path}: directory {directory} does not exist")
    if not os.access(directory, os.W_OK):
        raise ConfigError(f"--out {path}: directory {directory} is not writable")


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
    from maglevd.offline_sim import run_sim   # numba import only once the input is known good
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


def cmd_report(args):
    from maglevd.log_reader import LogError
    from maglevd.report import analyse, format_text, report_json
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
