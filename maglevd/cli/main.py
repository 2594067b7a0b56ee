"""The `maglevd` command line: each command group registers its own subcommands."""
import argparse
import os
import sys

from maglevd.cli import campaign, card, daemon, logs, sim
from maglevd.cli.common import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED

GROUPS = (sim, daemon, logs, card, campaign)


def build_parser():
    parser = argparse.ArgumentParser(prog="maglevd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`maglevd status | head`): end quietly; Python flushes
        # stdout again at exit, so that goes to /dev/null rather than to a traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
