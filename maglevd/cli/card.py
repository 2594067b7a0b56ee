"""`maglevd card probe` and `maglevd card test`: a hardware card, before the daemon drives it."""
import json
import math
import sys

from maglevd.cli.common import fail
from maglevd.config.loader import ConfigError, load


def _hardware_config(args):
    config = load(args.config, args.set or [])
    if config["hal"]["backend"] != "comedi":
        raise ConfigError(f"hal.backend is {config['hal']['backend']!r}: `maglevd card` probes and tests a "
                          "hardware card (hal.backend: comedi; configs/comedi_example.yaml)")
    return config


def cmd_probe(args):
    from hal.channels import ChannelMap
    from hal.comedi_lib import ComediError
    from hal.comedi_probe import format_probe, probe
    try:
        config = _hardware_config(args)
        info = probe(config["hal"]["comedi"], ChannelMap.from_config(config["hal"]))
    except (ConfigError, ComediError) as e:
        return fail(e)
    print(json.dumps(info, indent=2) if args.json else format_probe(info))
    return 0 if info["ok"] else 1


def cmd_test(args):
    from hal.comedi_lib import ComediError
    from maglevd.daemon.host_lock import HostConflict
    try:
        config = _hardware_config(args)
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise ConfigError(f"--seconds: must be a positive number, got {args.seconds}")
        from maglevd.tools.card_test import format_card_test, run_card_test
        result = run_card_test(config, args.seconds)
    except (ConfigError, ComediError, HostConflict) as e:
        return fail(e)
    print(format_card_test(result, len(config["hal"]["adc_names"])))
    sys.stdout.flush()
    return 0 if result.keeps_up() and result.outputs_safe else 1


def register(sub):
    """Add this group's subcommands to the `maglevd` parser."""
    p = sub.add_parser("card", help="probe or exercise the I/O card (hal.backend: comedi)")
    cards = p.add_subparsers(dest="card_command", required=True)
    for name, func, text in (("probe", cmd_probe, "what the card offers (driver, board, subdevices, channels, "
                                                  "maxdata, ranges) and whether it matches the config"),
                             ("test", cmd_test, "run the loop at the configured rate with the outputs at their "
                                                "safe value; per-cycle I/O time and whether the card keeps up")):
        q = cards.add_parser(name, help=text, description=text)
        q.add_argument("--config", help="YAML configuration file (hal.backend: comedi)")
        q.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key (repeatable)")
        if name == "probe":
            q.add_argument("--json", action="store_true", help="as JSON")
        else:
            q.add_argument("--seconds", type=float, default=5.0, help="how long (default 5)")
        q.set_defaults(func=func)
