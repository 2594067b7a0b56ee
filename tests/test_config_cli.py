"""`maglevd config` through the real CLI, and the endpoint check's error message."""
import os

import pytest
import yaml

from maglevd.config.loader import defaults
from maglevd.config.schema import SCHEMA
from maglevd.net.telemetry import check_endpoint
from tests.conftest import REPO, maglevd

DEFAULT = os.path.join(REPO, "configs", "default.yaml")


def test_config_without_a_file_prints_the_defaults_and_any_set():
    r = maglevd("config")
    assert r.returncode == 0, r.stderr
    assert yaml.safe_load(r.stdout) == defaults()
    r = maglevd("config", "--set", "loop.rate_hz=1000")
    assert r.returncode == 0, r.stderr
    assert yaml.safe_load(r.stdout)["loop"]["rate_hz"] == 1000


def test_config_with_a_file_merges_it():
    r = maglevd("config", "--config", DEFAULT, "--set", "sim.seed=3")
    assert r.returncode == 0, r.stderr
    config = yaml.safe_load(r.stdout)
    assert config["sim"]["seed"] == 3 and config["plant"]["initial"]["X"] == 1.0e-5


def test_sim_still_needs_a_config_file(tmp_path):
    r = maglevd("sim", "--duration", "0.1", "--out", str(tmp_path / "out.mcap"))
    assert r.returncode == 2 and "--config" in r.stderr, r.stderr


@pytest.mark.parametrize("text", ["", "\n  \n", "# nothing here\n"])
def test_an_empty_config_file_is_refused(tmp_path, text):
    cfg = tmp_path / "empty.yaml"
    cfg.write_text(text)
    r = maglevd("config", "--config", str(cfg))
    assert r.returncode == 2, r.stderr
    assert f"{cfg}: empty configuration; " in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert r.stdout == ""


def test_a_truncated_config_file_gets_the_yaml_error_with_the_file_name(tmp_path):
    cfg = tmp_path / "cut.yaml"
    cfg.write_text("plant:\n  initial: {X: 1.0e-5, the")
    r = maglevd("config", "--config", str(cfg))
    assert r.returncode == 2, r.stderr
    assert f"{cfg}: invalid YAML at line 2" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_keys_that_only_together_are_wrong_are_refused_naming_both(tmp_path):
    """A ramp's acceleration and deceleration shares (controllers/reference.py) are each
    within 0..1, but together they may not exceed its time."""
    r = maglevd("config", "--config", DEFAULT, "--set", "controller.reference_acceleration.Z=0.5")
    assert r.returncode == 2, r.stderr
    assert "controller.reference_acceleration.Z (0.5) + controller.reference_deceleration (0.6) exceed 1" in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    r = maglevd("config", "--config", DEFAULT, "--set", "controller.reference_acceleration.Z=0.4")
    assert r.returncode == 0, r.stderr
    # a null share is each controller's own (the kinematic PID's Z ramp spends 0.2 accelerating), and a
    # live switch can run any of them: checked whichever controller the config selects
    for selected in ("controller.type=pid", "controller.type=adaptive"):
        r = maglevd("config", "--config", DEFAULT, "--set", selected, "--set", "controller.reference_deceleration=0.9")
        assert r.returncode == 2, r.stderr
        assert "reference_acceleration.Z (null: the pid_kinematic controller's own 0.2)" in r.stderr, r.stderr
    r = maglevd("config", "--config", DEFAULT, "--set", "controller.reference_deceleration=0.9", "--set",
                "controller.reference_acceleration.Z=0.0")
    assert r.returncode == 0, r.stderr


def _get(config, key):
    for part in key.split("."):
        config = config[part]
    return config


@pytest.mark.parametrize("what,endpoint,key", [
    ("daemon.control_endpoint", "tcp://0.0.0.0:9873", "daemon.allow_remote_control"),
    ("telemetry", "tcp://192.168.1.5:9872", "telemetry.allow_remote"),
])
def test_a_non_loopback_endpoint_error_names_the_key_that_allows_it(what, endpoint, key):
    _get(SCHEMA, key)                                   # a real key
    with pytest.raises(ValueError) as e:
        check_endpoint(endpoint, False, what)
    message = str(e.value)
    assert f"set {key}: true" in message and endpoint in message, message
    check_endpoint(endpoint, True, what)                # allowed: no error
    check_endpoint("tcp://127.0.0.1:9872", False, what)
    with pytest.raises(ValueError, match="set some.key: true"):
        check_endpoint(endpoint, False, what, allow_key="some.key")


def test_the_endpoint_error_points_at_a_real_readme_section():
    with pytest.raises(ValueError) as e:
        check_endpoint("tcp://0.0.0.0:9872", False, "telemetry")
    with open(os.path.join(REPO, "README.md"), encoding="utf-8") as f:
        readme = f.read()
    assert '(see README.md, "The real-time daemon", Security)' in str(e.value)
    assert "\n## The real-time daemon\n" in readme
    section = readme.split("\n## The real-time daemon\n")[1].split("\n## ")[0]
    assert "**Security.**" in section and "allow_remote_control" in section


def test_a_logged_config_from_before_a_key_existed_is_completed_with_what_the_code_did_then():
    """maglevd.log.reader completes a log's config (loader.complete): a key added
    since takes its `absent` value where the schema gives one (the adaptive law's
    hold of its estimates did not exist: False, not today's default True), else
    its default; a missing section is filled whole."""
    from maglevd.config.loader import complete
    old = defaults()
    del old["controller"]["adaptive"]["hold_when_saturated"]
    del old["controller"]["observer"]["mass_from_load"]
    del old["plant"]["payload_mass"]
    del old["log"]
    assert defaults()["controller"]["adaptive"]["hold_when_saturated"] is True
    done = complete(old)
    assert done["controller"]["adaptive"]["hold_when_saturated"] is False
    assert done["controller"]["observer"]["mass_from_load"] is False       # the nominal model, as before
    assert done["plant"]["payload_mass"] == defaults()["plant"]["payload_mass"]
    assert done["log"] == defaults()["log"]
    assert complete(defaults()) == defaults()                 # a complete config is left as it is
