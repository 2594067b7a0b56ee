"""The opt-in automatic reset's policy (maglevd.daemon.auto_reset)."""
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
