"""`maglevd sim` and `maglevd config`: the simulated stage in lockstep, and the effective configuration."""
import math
import sys

from maglevd.cli.common import EXIT_INTERRUPTED, check_output_path, fail, interrupt_on_sigterm, refuse_existing
from maglevd.config.loader import ConfigError, apply_override, load


def cmd_sim(args):
    try:
        config = load(args.config, args.set or [])
        if args.controller is not None:
            apply_override(config, "controller.type", args.controller, "--controller")
        if args.seed is not None:
            apply_override(config, "sim.seed", args.seed, "--seed")
        if config["hal"]["backend"] != "sim":
            raise ConfigError(f"hal.backend is {config['hal']['backend']!r}: `maglevd sim` runs the simulated stage "
                              "in lockstep, faster than real time; a hardware card runs under `maglevd run`")
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ConfigError(f"--duration: must be a positive number of seconds, got {args.duration}")
        check_output_path(args.out)
    except ConfigError as e:
        return fail(e)
    refused = refuse_existing(args.out, None, args.force, "--out")
    if refused is not None:
        return refused
    from maglevd.tools.offline_sim import run_sim  # numba import only once the input is known good
    interrupt_on_sigterm()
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
        return fail(e)
    sys.stdout.write(yaml.safe_dump(config, sort_keys=False))
    return 0


def register(sub):
    """Add this group's subcommands to the `maglevd` parser."""
    p = sub.add_parser("sim", help="run the loop against the simulated stage, in lockstep, logging every sample to MCAP")
    p.add_argument("--config", required=True, help="YAML configuration file")
    p.add_argument("--duration", type=float, required=True, help="simulated seconds")
    p.add_argument("--out", required=True, help="output MCAP file")
    p.add_argument("--controller", help="controller.type (none, ...)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
    p.add_argument("--seed", type=int, help="sim.seed")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sim)
    p = sub.add_parser("config", help="print the effective configuration (defaults + file + --set), validated")
    p.add_argument("--config", help="YAML configuration file (default: none, the defaults)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
    p.set_defaults(func=cmd_config)
