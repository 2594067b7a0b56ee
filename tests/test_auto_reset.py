"""The opt-in automatic reset's policy (maglevd.daemon.auto_reset)."""
import pytest

from maglevd.config.loader import defaults
from maglevd.daemon.auto_reset import AutoReset


def _policy(enabled=True, **kw):
    config = defaults()
    config["safety"]["auto_reset"].update(enabled=enabled, **kw)
    clock = [0.0]
    return AutoReset(config, now=lambda: clock[0]), clock


def test_off_by_default_and_never_for_a_sensor_fault():
    assert not AutoReset(defaults()).due({"cause": "overruns"})
    policy, clock = _policy()
    clock[0] = 10.0
    assert not policy.due({"cause": "sensor_range"})


def test_an_overrun_burst_is_reset_after_the_holdoff_at_most_max_resets_per_window():
    policy, clock = _policy(max_resets=2, window_s=60.0, holdoff_s=1.0)
    fault = {"cause": "overruns"}
    assert not policy.due(fault)            # just latched
    clock[0] = 1.0
    assert policy.due(fault)
    policy.done()
    for t in (2.0, 3.0):                    # a second burst
        clock[0] = t
        policy.due(fault)
    assert policy.due(fault)
    policy.done()
    clock[0] = 10.0
    policy.due(fault)
    clock[0] = 20.0
    assert not policy.due(fault)            # two in the window already
    clock[0] = 70.0
    assert policy.due(fault)                # the window has moved on


def test_the_daemon_re_arms_by_itself_after_an_overrun_burst(daemon_env, tmp_path):
    """Through a real daemon: the card stops answering for 4 ms (the outputs held: the
    card's own watchdog off), the catch-up cycles overrun, `overruns` latches, and with
    safety.auto_reset on the daemon resets it by itself after the hold-off, logged.
    (A stall much longer than this lets the laterally unstable carrier drift out of
    its sensors' range first: that is a sensor fault, which waits for an operator.)"""
    import json

    import yaml

    from tests.conftest import cli
    from tests.mcap_read import longest_stall, read_log
    cfg = yaml.safe_load(open(daemon_env["config"]))
    cfg["safety"] = {"enabled": True, "auto_reset": {"enabled": True, "holdoff_s": 0.5}}
    cfg["hal"] = {"card_watchdog_ms": 0.0}
    cfg["daemon"] = dict(cfg["daemon"], fault_after_overruns=10, overrun_policy="catch_up")
    cfg["sim"] = {"events": [{"t": 2.0, "kind": "card_hang", "value": 0.004}]}
    path = tmp_path / "auto.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(daemon_env, "run", "--config", str(path), "--log", daemon_env["log"], "--duration", "5")
    events = read_log(daemon_env["log"], "/maglev/event")
    resets = [json.loads(e["detail"]) for e in events if e["kind"] == "auto_reset"]
    faults = [json.loads(e["detail"]) for e in events if e["kind"] == "fault"]
    stall_s, stall_at = longest_stall(daemon_env["log"])
    if stall_s > 0.12 and any(f["cause"] in ("sensor_range", "travel") for f in faults):
        pytest.skip(f"the host held the loop up {stall_s:.3f} s at t = {stall_at:.3f} s: the carrier was "
                    f"lost for real (a sensor fault, which waits for an operator), not what this tests")
    assert any(f["cause"] == "overruns" for f in faults), (faults, r.stderr, stall_s, stall_at)
    assert resets and resets[0]["ok"] is True and resets[0]["cleared"]["cause"] == "overruns", resets
