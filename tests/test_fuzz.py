"""Property-based fuzzing (hypothesis) of the config loader and the control protocol:
whatever comes in, a validated result or a clear error, never a crash or a hang."""
import math
import os

import msgpack
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from maglevd.config.loader import ConfigError, apply_override, defaults, load, parse_override
from maglevd.net.control_server import MAX_REQUEST_BYTES, ControlServer, decode_request
from tests.conftest import REPO

DEFAULT_YAML = os.path.join(REPO, "configs", "default.yaml")
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                        HealthCheck.function_scoped_fixture])
scalars = st.none() | st.booleans() | st.integers(-10**12, 10**12) | st.floats(allow_nan=True) | st.text(max_size=20)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=12), inner,
                                                                                           max_size=6), max_leaves=25)
known_keys = ["loop", "loop.rate_hz", "plant", "plant.payload_mass", "plant.initial.X", "controller.type",
              "controller.pid.kinematic.kp", "controller.adaptive.gamma.v3", "sim.events", "hal.adc_scale",
              "safety.travel.X", "daemon.priority", "telemetry.endpoint", "log.compression", "nonsense.key"]


def _nested(key, value):
    out = value
    for part in reversed(key.split(".")):
        out = {part: out}
    return out


@FUZZ
@given(st.sampled_from(known_keys), values)
@example(key="sim.events", value=[{"": None, "0E0": None}])    # YAML reads 0E0 as a float: keys of two types
def test_config_files_either_load_or_name_what_is_wrong(tmp_path, key, value):
    path = tmp_path / "fuzz.yaml"
    try:
        text = yaml.safe_dump(_nested(key, value))
    except yaml.YAMLError:
        return
    path.write_text(text)
    try:
        config = load(str(path))
    except ConfigError as e:
        assert str(path) in str(e)
        return
    assert math.isfinite(config["loop"]["rate_hz"]) and 0 < config["loop"]["rate_hz"] <= 100000


@FUZZ
@given(st.text(max_size=200))
def test_arbitrary_yaml_text_never_crashes_the_loader(tmp_path, text):
    path = tmp_path / "text.yaml"
    path.write_text(text)
    try:
        load(str(path))
    except ConfigError as e:
        assert str(path) in str(e)


@FUZZ
@given(st.lists(st.sampled_from(["", "   ", "# a comment", "    # indented comment", "#"]), max_size=8))
def test_a_file_with_nothing_but_blanks_and_comments_is_refused_as_empty(tmp_path, lines):
    path = tmp_path / "empty.yaml"
    path.write_text("\n".join(lines))
    with pytest.raises(ConfigError, match="empty configuration") as e:
        load(str(path))
    assert str(path) in str(e.value)


def test_every_truncation_of_the_default_config_loads_or_names_the_file(tmp_path):
    path = tmp_path / "cut.yaml"
    with open(DEFAULT_YAML, encoding="utf-8") as f:
        text = f.read()
    first_key = text.index("\nloop:") + 1
    for n in range(len(text)):
        path.write_text(text[:n])
        try:
            load(str(path))
        except ConfigError as e:
            assert str(path) in str(e)
            if n <= first_key:                            # nothing but the header comments
                assert "empty configuration" in str(e)
        else:
            assert n > first_key


@FUZZ
@given(st.sampled_from(known_keys), st.text(max_size=40))
def test_set_overrides_either_apply_or_name_the_key(key, raw):
    config = defaults()
    try:
        k, v = parse_override(f"{key}={raw}")
        apply_override(config, k, v, f"--set {k}")
    except ConfigError as e:
        assert "--set" in str(e)


class RecordingApi:
    """The daemon side of the protocol, recording what the server asked of it."""
    pid = 1

    def __init__(self):
        self.calls = []

    def status_dict(self):
        return {"state": "running"}

    def set_gains(self, values):
        self.calls.append(("set_gains", values))
        return {"ok": False, "error": "test"}

    def switch(self, name):
        self.calls.append(("switch", name))
        return {"ok": False, "error": "test"}

    def reset(self):
        return {"ok": True}

    def request_stop(self, reason):
        self.calls.append(("stop", reason))


def _server():
    server = ControlServer.__new__(ControlServer)       # handle() only: no socket needed
    server.api = RecordingApi()
    return server


def _check_reply(reply):
    assert isinstance(reply, dict) and isinstance(reply.get("ok"), bool)
    if not reply["ok"]:
        assert isinstance(reply.get("error"), str) and reply["error"]
    msgpack.packb(reply, default=str)                     # it can always be sent back


@FUZZ
@given(st.binary(max_size=2048))
def test_random_bytes_get_an_error_reply(raw):
    _check_reply(_server().handle(raw))


@FUZZ
@given(values)
def test_random_msgpack_structures_get_a_reply(obj):
    try:
        raw = msgpack.packb(obj)
    except (OverflowError, ValueError, TypeError):
        return
    _check_reply(_server().handle(raw))


@FUZZ
@given(st.sampled_from(["ping", "status", "set_gains", "switch", "reset", "stop", "shutdown", ""]),
       st.dictionaries(st.sampled_from(["values", "controller", "x"]), values, max_size=3))
def test_commands_with_wrong_argument_types_get_a_clear_reply(cmd, extra):
    _check_reply(_server().handle(msgpack.packb({"cmd": cmd, **extra}, default=str)))


def test_huge_and_deeply_nested_requests_are_refused_quickly():
    deep = 0
    for _ in range(10_000):
        deep = [deep]
    try:
        raw = msgpack.packb(deep)
    except ValueError:
        raw = b"\x91" * 10_000 + b"\x00"
    for payload in (raw, b"\x92" * 200_000, msgpack.packb({"cmd": "set_gains", "values": {"k": "x" * (2 * MAX_REQUEST_BYTES)}})):
        _, err = decode_request(payload)
        reply = err or _server().handle(payload)
        _check_reply(reply)
        assert not reply["ok"]
