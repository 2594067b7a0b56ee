"""`maglevd replay`: publishing a log as telemetry, and --verify against the controller kernels."""
import threading

import msgpack
import numpy as np
import pytest
import yaml
import zmq

from maglevd.config.loader import defaults
from maglevd.log.format import EVENT_SCHEMA, FORMAT_VERSION, log_time_ns, sample_message
from maglevd.log.mcap_writer import McapLogWriter
from maglevd.log.reader import Log
from maglevd.tools.offline_sim import run_sim
from maglevd.tools.replay import replay_log
from maglevd.tools.verify import verify_log
from tests.conftest import maglevd


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    config = defaults()
    config["loop"]["rate_hz"] = 10000.0
    config["controller"]["type"] = "adaptive"
    config["plant"]["initial"]["X"] = 3e-4
    config["controller"]["excitation"].update(dof="Z", amplitude=5e-6, start=0.05, duration=0.2)
    run_sim(config, 0.4, str(path), progress=False)
    return path


def _rewrite(src, dst, change):
    """Copy a log's samples, config and events into a new file, letting change() edit the columns."""
    with Log(src) as log:
        cols = log.columns("/maglev/sample")
        events = log.events()
        config = log.config
    cols = change({k: v.copy() for k, v in cols.items()})
    w = McapLogWriter(dst)
    ch = w.register_proto("/maglev/sample", sample_message(10, 5))
    ev = w.register_json("/maglev/event", "maglevd.Event", EVENT_SCHEMA)
    w.add_metadata("maglevd.config", {"yaml": yaml.safe_dump(config), "format_version": FORMAT_VERSION})
    for e in events:
        w.write_json(ev, int(log_time_ns([e["t"]])[0]), e)
    w.write_block(log_time_ns(cols["t"]), {ch: cols})
    w.close()


def test_replay_publishes_every_decimated_sample_in_order(sim_log):
    ctx = zmq.Context.instance()
    probe = ctx.socket(zmq.SUB)
    port = probe.bind_to_random_port("tcp://127.0.0.1")     # a free port for the replay's PUB to bind
    probe.close(0)
    endpoint = f"tcp://127.0.0.1:{port}"
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"maglev/")
    sub.setsockopt(zmq.RCVTIMEO, 5000)
    result = {}
    th = threading.Thread(target=lambda: result.update(replay_log(sim_log, speed=0, endpoint=endpoint, wait_s=1.0,
                                                                  progress=False)))
    th.start()
    sub.connect(endpoint)
    seqs, statuses = [], 0
    while True:
        try:
            topic, payload = sub.recv_multipart()
        except zmq.Again:
            break
        msg = msgpack.unpackb(payload)
        if topic == b"maglev/sample":
            seqs.append(msg["seq"])
            assert set(msg) >= {"timestamp", "pose", "ref", "error", "i", "i_cmd", "dac_v", "timing"}
        else:
            statuses += 1
            assert msg["state"] == "replay"
        if len(seqs) == 4000 // 10:
            break
    th.join(30)
    sub.close(0)
    assert seqs == list(range(0, 4000, 10))                  # 10 kHz log at 1 kHz telemetry, none missing
    assert statuses >= 1 and result["published"] == 400


def test_verify_passes_on_the_untouched_log(sim_log):
    res = verify_log(sim_log)
    assert res.ok, res.message
    assert res.samples_checked == res.samples == 4000


def test_verify_fails_naming_the_sample_when_one_adc_code_is_altered(sim_log, tmp_path):
    def alter(cols):
        cols["adc"][1234, 2] += 1                            # one LSB on one gap sensor
        return cols
    bad = tmp_path / "altered.mcap"
    _rewrite(sim_log, bad, alter)
    res = verify_log(bad)
    assert not res.ok
    assert res.divergence["sample"] >= 1234                  # the controller reacts at or after the change
    assert res.divergence["sample"] <= 1236
    r = maglevd("replay", str(bad), "--verify")
    assert r.returncode == 1 and f"sample {res.divergence['sample']}" in r.stdout
    same = tmp_path / "same.mcap"
    _rewrite(sim_log, same, lambda cols: cols)
    assert verify_log(same).ok


def test_verify_refuses_a_log_with_missing_samples(sim_log, tmp_path):
    def drop(cols):
        keep = np.ones(len(cols["seq"]), bool)
        keep[2000] = False
        return {k: v[keep] for k, v in cols.items()}
    holey = tmp_path / "holey.mcap"
    _rewrite(sim_log, holey, drop)
    res = verify_log(holey)
    assert not res.ok and "missing" in res.message and res.samples_checked == 0


def test_bad_logs_get_a_clear_message_not_a_traceback(sim_log, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(sim_log.read_bytes()[: sim_log.stat().st_size // 2])
    foreign = tmp_path / "foreign.mcap"
    w = McapLogWriter(foreign)
    w.register_json("/other", "x", {"type": "object"})
    w.close()
    text = tmp_path / "notes.mcap"
    text.write_text("these are not the logs you are looking for")
    for path, words in ((cut, "not a complete MCAP"), (foreign, "not a maglevd log"), (text, "not a complete MCAP"),
                        (tmp_path / "missing.mcap", "cannot open")):
        for args in (["replay", str(path), "--verify"], ["replay", str(path), "--speed", "0"], ["report", str(path)]):
            r = maglevd(*args)
            assert r.returncode == 2, (args, r.stderr)
            assert words in r.stderr and "Traceback" not in r.stderr, r.stderr
