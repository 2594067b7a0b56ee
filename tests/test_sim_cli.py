"""`maglevd sim` through the real CLI in a subprocess."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import REPO, maglevd
from tests.mcap_read import raw_payloads, read_log, stream_messages, summary

DEFAULT = os.path.join(REPO, "configs", "default.yaml")
OPEN_LOOP = os.path.join(REPO, "configs", "open_loop.yaml")


def test_sim_logs_every_sample_with_consecutive_seq(tmp_path):
    out = tmp_path / "run.mcap"
    r = maglevd("sim", "--config", OPEN_LOOP, "--duration", "0.25", "--out", str(out), "--set", "loop.rate_hz=10000")
    assert r.returncode == 0, r.stderr
    samples = read_log(out, "/maglev/sample")
    truth = read_log(out, "/sim/truth")
    assert len(samples) == len(truth) == 2500
    seq = np.array([s.seq for s in samples])
    np.testing.assert_array_equal(seq, np.arange(2500))
    t = np.array([s.t for s in samples])
    np.testing.assert_allclose(t, seq / 10000.0)
    assert all(len(s.adc) == 10 and len(s.dac) == 5 and len(s.i) == 5 for s in samples[:10])
    events = read_log(out, "/maglev/event")
    # open loop, X runs to its stop: the safety monitor says so, once
    assert [e["kind"] for e in events] == ["start", "fault", "stop"]
    assert any(cause in events[1]["detail"] for cause in ("sensor_range", "travel"))
    s = summary(out)
    assert {c.topic for c in s.channels.values()} == {"/maglev/sample", "/sim/truth", "/maglev/event"}
    assert all(c.schema_id != 0 for c in s.channels.values())
    # while it moves slowly (first 0.1 s; later the 3.3 kHz sensors lag and then
    # saturate at the stop) the measured pose is the true pose to within the noise
    X = np.array([m.X for m in samples[:1000]])
    X_true = np.array([m.X for m in truth[:1000]])
    assert np.abs(X - X_true).max() < 5e-6
    assert X_true[-1] > 5 * X_true[0]          # and it is running away: open loop


def test_same_seed_gives_identical_samples_and_another_seed_does_not(tmp_path):
    logs = []
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        out = tmp_path / f"{name}.mcap"
        r = maglevd("sim", "--config", DEFAULT, "--duration", "0.1", "--out", str(out), "--seed", str(seed))
        assert r.returncode == 0, r.stderr
        logs.append(raw_payloads(out, "/maglev/sample"))
    assert logs[0] == logs[1]
    assert logs[0] != logs[2]


@pytest.mark.parametrize("seed", [0, 7, 2**63])
def test_seeding_prints_no_overflow_warning(tmp_path, seed):
    out = tmp_path / "run.mcap"
    env = {**os.environ, "PYTHONWARNINGS": "error::RuntimeWarning"}
    r = maglevd("sim", "--config", DEFAULT, "--duration", "0.01", "--out", str(out), "--seed", str(seed), "--quiet",
                env=env)
    assert r.returncode == 0, r.stderr
    assert "Warning" not in r.stderr, r.stderr


def test_a_seed_gives_the_same_noise_sequence_as_ever():
    from sim_plant.rng import new_rng, next_u64
    # the state numpy's uint64 wrap-around gave, and the first outputs logs have always had
    for seed in (0, 1, 7, 2**32, 2**63 - 1, 2**63, 2**64 - 1):
        assert int(new_rng(seed)[0]) == (seed * 0x9E3779B97F4A7C15 + 1) % 2**64
    state = new_rng(7)
    assert [int(next_u64(state)) for _ in range(3)] == [9648886400068060533, 5266705631892356520,
                                                        14646652180046636950]
    with pytest.raises(ValueError):
        new_rng(2**64)


@pytest.mark.parametrize("args,option", [(["--controller", "pidd"], "--controller"), (["--seed", "-1"], "--seed")])
def test_a_bad_option_is_reported_as_the_option_typed(tmp_path, args, option):
    out = tmp_path / "out.mcap"
    r = maglevd("sim", "--config", DEFAULT, "--duration", "0.1", "--out", str(out), *args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"maglevd: error: {option}: ") and "--set" not in r.stderr, r.stderr
    assert not out.exists()


def test_an_existing_output_is_refused_unless_forced(tmp_path):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"precious")
    r = maglevd("sim", "--config", DEFAULT, "--duration", "0.01", "--out", str(out), "--quiet")
    assert r.returncode == 2 and str(out) in r.stderr and "--force" in r.stderr, r.stderr
    assert out.read_bytes() == b"precious"
    r = maglevd("sim", "--config", DEFAULT, "--duration", "0.01", "--out", str(out), "--quiet", "--force")
    assert r.returncode == 0, r.stderr
    assert len(read_log(out, "/maglev/sample")) == 200


BAD = [
    ("plant:\n  paylod_mass: 0.1\n", "plant.paylod_mass"),
    ("plant:\n  payload_mass: heavy\n", "plant.payload_mass"),
    ("plant:\n  carrier_mass: -0.5\n", "plant.carrier_mass"),
    ("loop:\n  rate_hz: 0\n", "loop.rate_hz"),
    ("loop:\n  rate_hz: 150000\n", "loop.rate_hz"),
    ("controller:\n  type: magic\n", "controller.type"),
    ("sim:\n  events: [{t: 0.1, kind: teleport, value: 1}]\n", "sim.events[0].kind"),
    ("plant: [1, 2\n", "invalid YAML"),
    ("", "empty configuration"),
    ("# only a comment\n\n   \n", "empty configuration"),
    ("plant:\n  initial: {X: 1", "invalid YAML at line 2"),          # truncated mid-mapping
    ("plant:\n  payload_ma", "plant: expected a mapping"),            # truncated mid-key
]


@pytest.mark.parametrize("text,key", BAD)
def test_bad_config_is_refused_before_anything_runs(tmp_path, text, key):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    out = tmp_path / "out.mcap"
    r = maglevd("sim", "--config", str(cfg), "--duration", "0.1", "--out", str(out))
    assert r.returncode == 2
    assert key in r.stderr and str(cfg) in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("args,key", [
    (["--config", "/nonexistent/maglev.yaml"], "config file not found"),
    (["--config", DEFAULT, "--set", "plant.payload_mass=-1"], "--set plant.payload_mass"),
    (["--config", DEFAULT, "--set", "loop.rate_hz=-20"], "--set loop.rate_hz"),
    (["--config", DEFAULT, "--set", "nonsense"], "KEY=VALUE"),
    (["--config", DEFAULT, "--duration", "-1"], "--duration"),
])
def test_bad_command_line_is_refused(tmp_path, args, key):
    out = tmp_path / "out.mcap"
    argv = ["sim", *args, "--out", str(out)]
    if "--duration" not in args:
        argv += ["--duration", "0.1"]
    r = maglevd(*argv)
    assert r.returncode == 2 and key in r.stderr, r.stderr
    assert not out.exists()


def _start_long_sim(out):
    return subprocess.Popen([sys.executable, "-m", "maglevd.cli", "sim", "--config", DEFAULT, "--duration", "600",
                             "--out", str(out), "--quiet"], cwd=REPO, stderr=subprocess.PIPE, text=True)


def _wait_for_size(proc, path, size, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > size:
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    raise AssertionError("the sim wrote nothing")


def test_ctrl_c_finishes_a_valid_file(tmp_path):
    out = tmp_path / "run.mcap"
    proc = _start_long_sim(out)
    _wait_for_size(proc, out, 2_000_000)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    samples = read_log(out, "/maglev/sample")          # summary, footer and CRCs all valid
    seq = np.array([s.seq for s in samples])
    np.testing.assert_array_equal(seq, np.arange(len(seq)))
    events = read_log(out, "/maglev/event")
    assert events[-1]["kind"] == "stop" and "interrupted" in events[-1]["detail"]


def test_after_kill_9_the_complete_chunks_stay_readable(tmp_path):
    out = tmp_path / "run.mcap"
    proc = _start_long_sim(out)
    _wait_for_size(proc, out, 3_000_000)
    proc.kill()
    proc.wait(timeout=30)
    messages, _ = stream_messages(out, "/maglev/sample")
    assert len(messages) >= 2000                       # at least one whole chunk
    assert len(messages) % 2000 == 0                   # whole chunks only, nothing half-read
    seqs = [m.sequence for m in messages]
    assert seqs == list(range(len(seqs)))


def test_the_default_config_levitates(tmp_path):
    """configs/default.yaml (what install_service.sh installs) holds the carrier without a fault."""
    out = tmp_path / "default.mcap"
    r = maglevd("sim", "--config", DEFAULT, "--duration", "0.5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    events = read_log(out, "/maglev/event")
    assert [e["kind"] for e in events] == ["start", "stop"], events
    truth = read_log(out, "/sim/truth")
    late = truth[len(truth) // 2:]
    assert max(abs(m.X) for m in late) < 20e-6 and max(abs(m.Z) for m in late) < 20e-6
