"""Bounded logs: retention of the oldest complete files of a log name, and the
disk-free floor that pauses logging and resumes it by itself."""
import json
import os

import numpy as np

from maglevd.log import drain as drain_module
from maglevd.log.drain import LogDrain
from maglevd.log.retention import LogLimits, enforce, log_files
from maglevd.rt import shared as sh
from tests.mcap_read import read_log


def _files(d, names, size=1000):
    for k, name in enumerate(names):
        p = d / name
        p.write_bytes(b"x" * size)
        os.utime(p, (1000 + k, 1000 + k))          # oldest first
    return [str(d / n) for n in names]


def test_retention_keeps_the_newest_files_of_the_name_and_never_the_open_one(tmp_path):
    names = ["run.mcap", "run.1.mcap", "run-0001.mcap", "run-0002.mcap", "run-0003.mcap"]
    paths = _files(tmp_path, names + ["other.mcap", "run-notes.txt"])
    assert log_files(paths[0]) == paths[:5]
    gone = enforce(paths[0], open_path=paths[4], keep_files=3, max_total_bytes=0)
    assert gone == paths[:2]
    assert os.path.exists(paths[4]) and os.path.exists(tmp_path / "other.mcap")
    gone = enforce(paths[0], open_path=paths[4], keep_files=0, max_total_bytes=1500)   # the open file alone fits
    assert gone == paths[2:4] and os.path.exists(paths[4])


def _drain(tmp_path, limits):
    from hal.channels import ChannelMap
    from maglevd.config.loader import defaults
    from maglevd.log.sample_log import SampleLog
    from maglevd.rt.sample_row import RowLayout
    layout = RowLayout(10, 5, 0, 4)
    ring = sh.new_ring(4000, layout.width)
    status = sh.new_status()
    channels = ChannelMap.from_config(defaults()["hal"])
    d = LogDrain(lambda part: SampleLog(str(tmp_path / f"run-{part}.mcap"), layout, channels, 20000.0,
                                        block_rows=500), ring, status, np.zeros(80), 500, limits=limits)
    return d, ring, status


def _publish(ring, status, n):
    for _ in range(n):
        seq = int(status[sh.CYCLES])
        row = ring[seq % ring.shape[0]]
        row[:] = 0.0
        row[0], row[1] = seq / 20000.0, seq
        status[sh.CYCLES] = seq + 1


def test_below_the_disk_floor_logging_pauses_and_resumes_by_itself(tmp_path, monkeypatch):
    free = [10e9]
    monkeypatch.setattr(drain_module, "free_bytes", lambda path: free[0])
    d, ring, status = _drain(tmp_path, LogLimits(str(tmp_path / "run.mcap"), min_free_bytes=int(1e9)))
    _publish(ring, status, 1000)
    while d._drain_once():                                # a block at a time, until caught up
        pass
    d._check_disk()
    assert not d.paused
    free[0] = 0.5e9                                       # below the floor
    d._next_check = 0.0
    d._check_disk()
    assert d.paused
    _publish(ring, status, 700)
    d._drain_once()
    assert d.paused_samples == 700 and d.dropped == 0
    free[0] = 1.1e9                                       # above the floor, below 1.2x: still paused
    d._next_check = 0.0
    d._check_disk()
    assert d.paused
    free[0] = 5e9
    d._next_check = 0.0
    d._check_disk()
    assert not d.paused
    _publish(ring, status, 300)
    while d._drain_once():
        pass
    d._submit_if_due(force=True)
    d.close()
    kinds = [e["kind"] for e in read_log(d.files[0], "/maglev/event")]
    assert "log_paused" in kinds and "log_resumed" in kinds
    resumed = next(json.loads(e["detail"]) for e in read_log(d.files[0], "/maglev/event") if e["kind"] == "log_resumed")
    assert resumed["paused_samples"] == 700
    assert len(read_log(d.files[0], "/maglev/sample")) == 1300       # every sample but the paused ones
