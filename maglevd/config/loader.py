"""Load, merge and validate a maglevd YAML configuration.

Validation happens before anything runs.  Every error names the key and where
it came from (the file, or ``--set``), as ``ConfigError``.
"""
import copy
import difflib
import math
import re

import yaml

from maglevd.config.param import NOT_SET
from maglevd.config.schema import RELATIONS, SCHEMA, Param
from sim_plant.events import EVENT_KINDS


class ConfigError(ValueError):
    """A configuration that cannot be run; the message names the key and file."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 5e-4 and 1e3 as floats (YAML 1.2), as people write them."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+][0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def read_yaml(text):
    return yaml.load(text, Loader=_Loader)


def defaults(schema=SCHEMA):
    """The configuration with every key at its default."""
    return {k: defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default) for k, v in schema.items()}


def complete(config, schema=SCHEMA):
    """A logged config with every key the schema has: a key the log's version did
    not have takes its Param.absent (what the code did before the key existed),
    else its default.  In place; returns config."""
    for k, v in schema.items():
        if isinstance(v, dict):
            if not isinstance(config.get(k), dict):
                config[k] = {}
            complete(config[k], v)
        elif k not in config:
            config[k] = copy.deepcopy(v.default if v.absent is NOT_SET else v.absent)
    return config


def _all_keys(schema, prefix=""):
    for k, v in schema.items():
        yield prefix + k
        if isinstance(v, dict):
            yield from _all_keys(v, prefix + k + ".")


def _unknown(key, source):
    close = difflib.get_close_matches(key, list(_all_keys(SCHEMA)), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return ConfigError(f"{source}: unknown key '{key}'{hint}")


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_number(key, v, spec, source, integer=False):
    what = "an integer" if integer else "a number"
    if not _is_number(v) or (integer and not isinstance(v, int)):
        raise ConfigError(f"{source}: {key}: expected {what}, got {v!r}")
    if not math.isfinite(v):
        raise ConfigError(f"{source}: {key}: must be finite, got {v!r}")
    if spec.gt is not None and not v > spec.gt:
        raise ConfigError(f"{source}: {key}: must be > {spec.gt}, got {v!r}")
    if spec.min is not None and v < spec.min:
        raise ConfigError(f"{source}: {key}: must be >= {spec.min}, got {v!r}")
    if spec.max is not None and v > spec.max:
        raise ConfigError(f"{source}: {key}: must be <= {spec.max}, got {v!r}")
    return float(v) if not integer else int(v)


def _check_events(key, v, source):
    if not isinstance(v, list):
        raise ConfigError(f"{source}: {key}: expected a list of events, got {v!r}")
    out = []
    for i, ev in enumerate(v):
        where = f"{key}[{i}]"
        if not isinstance(ev, dict):
            raise ConfigError(f"{source}: {where}: expected a mapping {{t, kind, channel, value, duration}}, "
                              f"got {ev!r}")
        extra = set(ev) - {"t", "kind", "channel", "value", "duration"}
        if extra:
            raise ConfigError(f"{source}: {where}: unknown key '{sorted(extra, key=str)[0]}'")
        if ev.get("kind") not in EVENT_KINDS:
            raise ConfigError(f"{source}: {where}.kind: expected one of {sorted(EVENT_KINDS)}, got {ev.get('kind')!r}")
        for field in ("t", "value"):
            if field not in ev:
                raise ConfigError(f"{source}: {where}.{field}: missing")
        t = _check_number(f"{where}.t", ev["t"], Param(0, "float", min=0.0), source)
        duration = _check_number(f"{where}.duration", ev.get("duration", 0.0), Param(0, "float", min=0.0), source)
        value = _check_number(f"{where}.value", ev["value"], Param(0, "float"), source)
        _, n_channels = EVENT_KINDS[ev["kind"]]
        channel = 0
        if n_channels is not None:
            if "channel" not in ev:
                raise ConfigError(f"{source}: {where}.channel: missing")
            channel = _check_number(f"{where}.channel", ev["channel"], Param(0, "int", min=0, max=n_channels - 1),
                                    source, integer=True)
        if ev["kind"] == "payload_step" and value < 0:
            raise ConfigError(f"{source}: {where}.value: payload mass must be >= 0, got {value!r}")
        out.append({"t": t, "kind": ev["kind"], "channel": channel, "value": value, "duration": duration})
    return out


def check_value(key, v, spec, source):
    """The validated (and normalised) value v for the key, or ConfigError."""
    if v is None:
        if spec.nullable:
            return None
        raise ConfigError(f"{source}: {key}: a value is required")
    kind = spec.kind
    if kind == "float":
        return _check_number(key, v, spec, source)
    if kind == "int":
        return _check_number(key, v, spec, source, integer=True)
    if kind == "bool":
        if not isinstance(v, bool):
            raise ConfigError(f"{source}: {key}: expected true or false, got {v!r}")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise ConfigError(f"{source}: {key}: expected a string, got {v!r}")
        if spec.choices and v not in spec.choices:
            raise ConfigError(f"{source}: {key}: expected one of {list(spec.choices)}, got {v!r}")
        return v
    if kind in ("floats", "ints", "strs"):
        what = {"floats": "numbers", "ints": "integers", "strs": "strings"}[kind]
        if not isinstance(v, list) or (spec.length is not None and len(v) != spec.length):
            raise ConfigError(f"{source}: {key}: expected a list of {spec.length} {what}, got {v!r}")
        if kind == "strs":
            if not all(isinstance(s, str) for s in v):
                raise ConfigError(f"{source}: {key}: expected strings, got {v!r}")
            for i, s in enumerate(v):
                if spec.choices and s not in spec.choices:
                    raise ConfigError(f"{source}: {key}[{i}]: expected one of {list(spec.choices)}, got {s!r}")
            return list(v)
        item = Param(0, kind[:-1], gt=spec.gt, min=spec.min, max=spec.max)
        return [_check_number(f"{key}[{i}]", x, item, source, integer=kind == "ints") for i, x in enumerate(v)]
    if kind == "events":
        return _check_events(key, v, source)
    raise AssertionError(f"schema kind {kind!r}")


def _merge(base, user, schema, source, prefix=""):
    if not isinstance(user, dict):
        raise ConfigError(f"{source}: {prefix.rstrip('.') or 'top level'}: expected a mapping, got {user!r}")
    for k, v in user.items():
        key = prefix + str(k)
        if k not in schema:
            raise _unknown(key, source)
        spec = schema[k]
        if isinstance(spec, dict):
            _merge(base[k], v, spec, source, key + ".")
        else:
            base[k] = check_value(key, v, spec, source)


def parse_override(text):
    """'dotted.key=value' -> (key, value); the value is read as YAML."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected KEY=VALUE")
    key, raw = text.split("=", 1)
    try:
        value = read_yaml(raw) if raw.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"--set {text}: value is not valid YAML ({e})") from None
    return key.strip(), value


def apply_override(config, key, value, source):
    """Set one dotted key in a validated config, validating the value."""
    parts = key.split(".")
    schema, node = SCHEMA, config
    for i, part in enumerate(parts):
        if not isinstance(schema, dict) or part not in schema:
            raise _unknown(key, source)
        if i == len(parts) - 1:
            spec = schema[part]
            if isinstance(spec, dict):
                _merge(node[part], value, spec, source, key + ".")
            else:
                node[part] = check_value(key, value, spec, source)
        else:
            schema, node = schema[part], node[part]


def _read_file(path):
    """The mapping in a YAML file, or ConfigError naming the file."""
    source = str(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except FileNotFoundError:
        raise ConfigError(f"{source}: config file not found") from None
    except OSError as e:
        raise ConfigError(f"{source}: cannot read config file ({e.strerror})") from None
    try:
        user = read_yaml(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{source}: invalid YAML{where}: {getattr(e, 'problem', None) or e}") from None
    if user is None:
        raise ConfigError(f"{source}: empty configuration; expected settings such as 'loop:' "
                          "(write {} to run on the defaults)")
    return user


def check_relations(config, source):
    """The checks across keys (schema.RELATIONS) that no one key's Param can make."""
    for relation in RELATIONS:
        problem = relation(config)
        if problem:
            raise ConfigError(f"{source}: {problem}")


def load(path=None, overrides=()):
    """The validated configuration from a YAML file (none: the defaults) and --set overrides."""
    config = defaults()
    if path is not None:
        _merge(config, _read_file(path), SCHEMA, str(path))
    for text in overrides:
        key, value = parse_override(text)
        apply_override(config, key, value, f"--set {key}")
    check_relations(config, " with ".join(([str(path)] if path is not None else []) + (["--set"] if overrides else []))
                    or "the defaults")
    return config
