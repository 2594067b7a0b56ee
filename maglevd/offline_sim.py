"""`maglevd sim`: the control cycle in lockstep with the simulated card.

The simulated clock advances by exactly one period per sample, as fast as the
machine allows; the compiled cycle runs a block of samples at a time and
Python writes each block to MCAP as one chunk, so no Python runs per sample.
Ctrl-C ends the run at a block boundary with a complete, valid file.
"""
import json
import time
from dataclasses import dataclass

import numpy as np
import yaml

from maglevd import __version__
from maglevd.cycle import run_lockstep
from maglevd.log_format import (
    EVENT_SCHEMA, FORMAT_VERSION, TRUTH_MESSAGE, log_time_ns, sample_columns, sample_message, truth_columns,
)
from maglevd.loop_setup import make_card, make_loop
from maglevd.mcap_log.writer import McapLogWriter
from maglevd.progress import Progress


@dataclass
class SimResult:
    samples: int
    sim_seconds: float
    wall_seconds: float
    interrupted: bool
    path: str


def _derived_metadata(derived):
    return {name: f"{value:.9g} {unit}  ({how})" for name, (value, unit, how) in derived.items()}


def run_sim(config, duration_s, out_path, progress=True):
    """Run `duration_s` of simulated time and log every sample to out_path."""
    rate = config["loop"]["rate_hz"]
    n_total = int(round(duration_s * rate))
    block = config["log"]["chunk_samples"]
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    read_adc, write_dac, control = loop.kernels
    rows = np.zeros((block, loop.layout.width))
    writer = McapLogWriter(out_path, compression=config["log"]["compression"], library=f"maglevd {__version__}",
                           profile="maglevd")
    done, interrupted = 0, False
    bar = Progress(duration_s) if progress else None
    t_wall = time.perf_counter()
    try:
        ch_sample = writer.register_proto("/maglev/sample", sample_message(card.channels.n_adc, card.channels.n_dac))
        ch_truth = writer.register_proto("/sim/truth", TRUTH_MESSAGE)
        ch_event = writer.register_json("/maglev/event", "maglevd.Event", EVENT_SCHEMA)
        config_yaml = yaml.safe_dump(config, sort_keys=False)
        writer.add_metadata("maglevd.config", {"yaml": config_yaml, "format_version": FORMAT_VERSION,
                                               "maglevd_version": __version__})
        writer.add_metadata("maglevd.derived", _derived_metadata(card.derived))
        writer.add_attachment("config.yaml", "application/yaml", config_yaml.encode())
        writer.write_json(ch_event, 0, {"t": 0.0, "kind": "start", "detail": json.dumps(
            {"mode": "lockstep", "rate_hz": rate, "controller": config["controller"]["type"],
             "seed": config["sim"]["seed"], "duration_s": duration_s})})
        for ev in config["sim"]["events"]:
            if ev["t"] <= duration_s:
                writer.write_json(ch_event, int(round(ev["t"] * 1e9)), {"t": ev["t"], "kind": "scenario",
                                                                          "detail": json.dumps(ev)})
        try:
            while done < n_total:
                n = min(block, n_total - done)
                run_lockstep(read_adc, write_dac, control, card.device, loop.io, loop.ctrl, loop.buf, rate, done,
                             rows[:n])
                writer.write_block(log_time_ns(rows[:n, 1], rate), {
                    ch_sample: sample_columns(rows[:n], loop.layout),
                    ch_truth: truth_columns(rows[:n], loop.layout)})
                done += n
                if bar:
                    bar.update(done / rate)
        except KeyboardInterrupt:
            interrupted = True
        t_end = max(done - 1, 0) / rate      # the last sample's time
        writer.write_json(ch_event, log_time_ns([max(done - 1, 0)], rate)[0], {
            "t": t_end, "kind": "stop", "detail": json.dumps({"reason": "interrupted" if interrupted else "done",
                                                              "samples": done})})
    finally:
        writer.close()
        card.close()
        if bar:
            bar.close(done / rate)
    return SimResult(done, done / rate, time.perf_counter() - t_wall, interrupted, str(out_path))
