"""The `maglevd` command line: each command group registers its own subcommands."""
import argparse
import sys

from maglevd.cli import daemon, logs, sim
from maglevd.cli.common import EXIT_INTERRUPTED

GROUPS = (sim, daemon, logs)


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
        return args.func(args)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
