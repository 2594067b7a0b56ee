"""`maglevd sim`: the control cycle in lockstep with the simulated card.

The simulated clock advances by exactly one period per sample, as fast as the
machine allows.  The compiled cycle runs a block of samples at a time (the GIL
released) while the sample log encodes and writes the previous block on its
own thread, so no Python runs per sample.  Ctrl-C (or SIGTERM) ends the run at
a block boundary with a complete, valid file.
"""
import json
import time
from dataclasses import dataclass

import numpy as np
import yaml

from hal.backends import make_card
from maglevd.log.sample_log import SampleLog
from maglevd.rt.wiring import make_loop
from maglevd.safety import faults
from maglevd.tools.progress import Progress


@dataclass
class SimResult:
    samples: int
    sim_seconds: float
    wall_seconds: float
    interrupted: bool
    path: str


def _derived_metadata(derived):
    return {name: f"{value:.9g} {unit}  ({how})" for name, (value, unit, how) in derived.items()}


def _log_fault(log, loop, rows, logged):
    """A `fault` event when the safety monitor latched within this block; returns
    whether a fault has been logged."""
    col = rows[:, loop.layout.fault]
    if col[-1] == 0 or (col[0] != 0 and logged):
        return logged
    k = int(np.argmax(col != 0))
    log.event(float(rows[k, 0]), "fault", json.dumps(faults.describe(loop.safety[1])))
    return True


def run_sim(config, duration_s, out_path, progress=True):
    """Run `duration_s` of simulated time and log every sample to out_path."""
    rate = config["loop"]["rate_hz"]
    n_total = int(round(duration_s * rate))
    block = config["log"]["chunk_samples"]
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    log = SampleLog(out_path, loop.layout, card.channels, rate, card=card, controllers=loop.logged,
                    compression=config["log"]["compression"], block_rows=block)
    done, interrupted, fault_logged = 0, False, False
    bar = Progress(duration_s) if progress else None
    t_wall = time.perf_counter()
    try:
        log.add_config(yaml.safe_dump(config, sort_keys=False), _derived_metadata(card.derived))
        log.event(0.0, "start", json.dumps({"mode": "lockstep", "rate_hz": rate, "seed": config["sim"]["seed"],
                                            "controller": config["controller"]["type"], "duration_s": duration_s}))
        for ev in config["sim"]["events"]:
            if ev["t"] <= duration_s:
                log.event(ev["t"], "scenario", json.dumps(ev))
        try:
            while done < n_total:
                n = min(block, n_total - done)
                rows = log.block()
                loop.entry.run_lockstep(card.device, loop.io, loop.ctrl, loop.safety, loop.buf, rate, done, rows[:n])
                fault_logged = _log_fault(log, loop, rows[:n], fault_logged)
                log.submit(rows, n)
                done += n
                if bar:
                    bar.update(done / rate)
        except KeyboardInterrupt:
            interrupted = True
        log.event(max(done - 1, 0) / rate, "stop",      # at the last sample's time
                  json.dumps({"reason": "interrupted" if interrupted else "done", "samples": done}))
    finally:
        log.close()
        card.close()
        if bar:
            bar.close(done / rate)
    return SimResult(done, done / rate, time.perf_counter() - t_wall, interrupted, str(out_path))
