"""`maglevd replay FILE.mcap`: publish a log on the telemetry, as if it were live.

The same topics and payloads as the daemon's telemetry (maglevd.net.telemetry),
decimated to the log's telemetry rate and paced by the logged times, divided
by --speed (0: as fast as possible).  Replay may block on a slow subscriber
rather than drop: unlike the live loop, nothing real-time waits on it.
"""
import time

import msgpack
import numpy as np
import zmq

from hal.channels import ChannelMap
from hal.stage_names import DOF_NAMES
from maglevd.log.reader import Log
from maglevd.net.telemetry import sample_payload
from maglevd.tools.progress import Progress

TOPICS = ("maglev/sample", "maglev/status")


def replay_log(path, speed=1.0, topics=TOPICS, endpoint=None, rate_hz=None, wait_s=0.5, progress=True,
               foxglove_port=None):
    """Publish; returns {samples, published, seconds}.  foxglove_port: also serve a
    Foxglove WebSocket on 127.0.0.1:port (maglevd.net.foxglove_bridge)."""
    with Log(path) as log:
        config = log.config
        s = log.columns("/maglev/sample")
        ctrl = log.columns(log.controller_topic) if log.has(log.controller_topic) else None
        timing = log.columns("/maglev/timing") if log.has("/maglev/timing") else None
        controller = log.controller_topic.rsplit("/", 1)[-1]
        log_rate = log.rate_hz
    n = len(s["t"])
    endpoint = endpoint or config["telemetry"]["endpoint"]
    step = max(1, int(round(log_rate / (rate_hz or config["telemetry"]["rate_hz"]))))
    lsb = ChannelMap.from_config(config["hal"]).dac_lsb_v
    pose = np.stack([s[k] for k in DOF_NAMES], axis=1)
    zeros = np.zeros((n, 5))
    ref = ctrl["ref"] if ctrl is not None and "ref" in ctrl and len(ctrl["ref"]) == n else zeros
    i_cmd = ctrl["i_cmd"] if ctrl is not None and "i_cmd" in ctrl and len(ctrl["i_cmd"]) == n else zeros
    late = timing["lateness_us"] if timing is not None else np.zeros(n)
    exe = timing["exec_us"] if timing is not None else np.zeros(n)
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.PUB)
    sock.setsockopt(zmq.SNDHWM, 1_000_000)
    sock.setsockopt(zmq.LINGER, 2000)
    try:
        sock.bind(endpoint)
    except zmq.ZMQError as e:
        sock.close(0)
        raise ValueError(f"cannot publish on {endpoint}: {e} (is a live maglevd using it? use --endpoint)") from None
    bridge = None
    if foxglove_port is not None:
        from maglevd.net.foxglove_bridge import FoxgloveBridge
        bridge = FoxgloveBridge(port=foxglove_port)

    def send(topic, payload):
        if bridge is not None:
            bridge.publish(topic, payload)
        sock.send_multipart([topic, msgpack.packb(payload)])

    bar = Progress(float(s["t"][-1] - s["t"][0]) if n else 0.0, label="replay") if progress else None
    time.sleep(wait_s)                                  # let subscribers connect (PUB drops before that)
    published = 0
    t_wall0 = time.perf_counter()
    t_log0 = float(s["t"][0]) if n else 0.0
    next_status = 0.0
    try:
        for k in range(0, n, step):
            if speed > 0:
                due = (s["t"][k] - t_log0) / speed
                wait = due - (time.perf_counter() - t_wall0)
                if wait > 0:
                    time.sleep(wait)
            if "maglev/sample" in topics:
                send(b"maglev/sample", sample_payload(s["t"][k], s["seq"][k], pose[k], ref[k], s["i"][k], i_cmd[k],
                                                      s["dac"][k] * lsb, late[k], exe[k]))
                published += 1
            if "maglev/status" in topics and s["t"][k] - t_log0 >= next_status:
                send(b"maglev/status", {
                    "timestamp": float(s["t"][k]), "state": "replay", "state_code": -1, "controller": controller,
                    "rate_hz": log_rate, "cycles": int(s["seq"][k]) + 1, "overruns": 0, "skipped": 0,
                    "dropped_log": 0, "dropped_telemetry": 0, "samples_logged": int(k + 1),
                    "lateness_us": {}, "exec_us": {}})
                next_status += 0.5
            if bar and k % (50 * step) == 0:
                bar.update(float(s["t"][k] - t_log0))
    finally:
        if bar:
            bar.close(float(s["t"][-1] - t_log0) if n else 0.0)
        sock.close()
        if bridge is not None:
            bridge.stop()
    return {"samples": n, "published": published, "seconds": time.perf_counter() - t_wall0}


__all__ = ["replay_log", "TOPICS"]
