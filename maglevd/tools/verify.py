"""`maglevd replay FILE --verify`: re-run the controller on the logged ADC codes
and check the DAC codes come out bit-identical.

What the log holds for it: the effective config (metadata), hence the initial
gains and controller state (both built deterministically from it); every
sample's ADC codes, time and DAC codes; `gains` and `switch` events with the
sample they took effect at.  The kernels are the loop's own
(maglevd.rt.cycle.controller_outputs), so a pass proves the log describes the
controller exactly.  A log with missing samples cannot be verified and says so.
"""
import copy
import json
import time
from dataclasses import dataclass

import numpy as np

from maglevd.config.loader import apply_override
from maglevd.controllers import bank
from maglevd.controllers.table import NAMES
from maglevd.log.reader import Log, LogError
from maglevd.rt.wiring import make_loop
from maglevd.safety import faults
from maglevd.safety.monitor import S_HOLDOFF, latch, try_reset


@dataclass
class VerifyResult:
    ok: bool
    samples_checked: int
    samples: int
    message: str
    divergence: dict | None = None
    seconds: float = 0.0


def _events(log):
    """(sample before which it applies, kind, detail) of what the loop did to the
    controller: gain changes, switches, resets, hold-offs of the safety checks (a
    park), and overrun faults (latched after their sample's cycle), in order."""
    out = []
    for e in log.events():
        kind = e.get("kind")
        if kind in ("gains", "switch", "reset", "hold_off"):
            detail = json.loads(e["detail"])
            out.append((int(detail["sample"]), kind, detail))
        elif kind == "fault":
            detail = json.loads(e["detail"])
            if detail.get("cause") == "overruns":
                out.append((int(detail["sample"]) + 1, "overruns", detail))
    return sorted(out, key=lambda x: x[0])


def verify_log(path):
    t_start = time.perf_counter()
    with Log(path) as log:
        config = log.config
        samples = log.columns("/maglev/sample")
        events = log.events()
        changes = _events(log)
    n = len(samples["seq"])
    if n == 0:
        return VerifyResult(False, 0, 0, "the log has no samples: nothing was verified")
    seq = samples["seq"].astype(np.int64)
    gaps = np.flatnonzero(np.diff(seq) != 1)
    if seq[0] != 0 or len(gaps):
        where = int(seq[0]) if seq[0] != 0 else int(seq[gaps[0]] + 1)
        return VerifyResult(False, 0, n, f"cannot verify: samples are missing from seq {where} on "
                                         "(the controller's state cannot be followed across the gap)")
    start = next((json.loads(e["detail"]) for e in events if e.get("kind") == "start"), {})
    realtime = start.get("mode") == "realtime"
    if changes and not realtime:
        return VerifyResult(False, 0, n, "a lockstep log with gain changes is not something maglevd writes")
    loop = make_loop(config, card=None, live_switch=realtime)     # the daemon runs the bank, sim one controller
    io, buf, safety = loop.io, loop.buf, loop.safety
    gains, state = loop.ctrl
    adc = np.ascontiguousarray(samples["adc"], dtype=np.int32)
    t = np.ascontiguousarray(samples["t"], dtype=np.float64)
    logged = samples["dac"].astype(np.int32)
    recomputed = np.zeros_like(logged)
    live_config = copy.deepcopy(config)
    bounds = [c[0] for c in changes if c[0] < n] + [n]
    s0 = 0
    pending = list(changes)
    for s1 in bounds:
        if s1 > s0:
            loop.entry.recompute_dac(io, (gains, state), safety, adc[s0:s1], t[s0:s1], s0, buf, recomputed[s0:s1])
            bad = np.flatnonzero(np.any(recomputed[s0:s1] != logged[s0:s1], axis=1))
            if len(bad):
                k = s0 + int(bad[0])
                c = int(np.flatnonzero(recomputed[k] != logged[k])[0])
                div = {"sample": k, "seq": int(seq[k]), "t": float(t[k]), "channel": config["hal"]["dac_names"][c],
                       "logged": int(logged[k, c]), "recomputed": int(recomputed[k, c])}
                return VerifyResult(False, k, n, f"DAC codes diverge at sample {k} (t = {t[k]:.6f} s), channel "
                                                 f"{div['channel']}: logged {div['logged']}, recomputed "
                                                 f"{div['recomputed']}", div, time.perf_counter() - t_start)
        while pending and pending[0][0] == s1:                 # applied before sample s1, as the loop does
            _, kind, detail = pending.pop(0)
            if kind == "overruns":
                latch(safety[1], faults.OVERRUNS, -1, s1 - 1)
            elif kind == "reset":
                if not try_reset(safety[0], safety[1]):
                    return VerifyResult(False, s1, n, f"the log resets a fault at sample {s1} that the "
                                                      "re-run still sees: the log and the controller disagree")
                _, fresh = bank.make_bank_arrays(live_config, active=int(gains[bank.ACTIVE]))
                state[:] = fresh
            elif kind == "hold_off":
                safety[1][S_HOLDOFF] = detail["samples"]
            elif kind == "gains":
                for key, value in detail["values"].items():
                    apply_override(live_config, key, value, "logged gains event")
                new, _ = bank.make_bank_arrays(live_config, active=int(gains[bank.ACTIVE]))
                gains[2:] = new[2:]
            else:
                index = NAMES.index(detail["controller"])
                if index != int(gains[bank.ACTIVE]):
                    gains[bank.PENDING] = gains[bank.ACTIVE] + 1.0
                    gains[bank.ACTIVE] = index
        s0 = s1
    return VerifyResult(True, n, n, f"all {n} samples: DAC codes bit-identical to the log", None,
                        time.perf_counter() - t_start)


__all__ = ["verify_log", "VerifyResult", "LogError"]
