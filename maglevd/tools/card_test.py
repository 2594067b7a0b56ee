"""`maglevd card test`: the loop at its configured rate against the card, outputs at
their safe value, and how long each cycle's I/O took.

The controller is `none` (every output 0 V, the safe value) and the safety
checks are off, so nothing the card reads (coils disconnected, sensors
unplugged) can move an output; every logged DAC code is checked to be the safe
code afterwards.  The loop thread asks for SCHED_FIFO and its CPU as the
daemon's does, after claiming that CPU host-wide (a running daemon's CPU is refused)."""
import copy
import threading
from dataclasses import dataclass

import numpy as np

from hal.backends import make_card
from hal.rt_clock import timespec
from maglevd.rt import shared as sh
from maglevd.rt.wiring import loop_params, make_loop
from maglevd.safety.monitor import SAFE_CODE

MAX_ROWS = 1 << 21          # the rows kept for the statistics (the last ones of a longer test)


@dataclass
class CardTest:
    rate_hz: float
    cycles: int
    io_us: np.ndarray            # per cycle: the insnlist call(s)' time
    write_us: np.ndarray         # the write insnlist's (output_timing: immediate)
    exec_us: np.ndarray
    late_us: np.ndarray
    overruns: int
    errors: int
    outputs_safe: bool
    features: dict
    rated: float | None
    calibration: str

    def keeps_up(self):
        """Every cycle's I/O fits in half a period and no cycle overran."""
        half = 0.5e6 / self.rate_hz
        return self.errors == 0 and self.overruns == 0 and float(np.percentile(self.io_us + self.write_us, 99)) < half


def run_card_test(config, seconds):
    """Run the card for `seconds` at loop.rate_hz; returns CardTest."""
    from hal.comedi_probe import rated_samples_per_s
    from maglevd.daemon import host_lock, rt_host
    config = copy.deepcopy(config)
    config["controller"]["type"] = "none"
    config["safety"]["enabled"] = False
    rate = config["loop"]["rate_hz"]
    cycles = max(1, int(round(seconds * rate)))
    card = make_card(config)
    card.open_for_warm_up()                      # compile / load the loop without touching the card
    warm = make_loop(config, card, live_switch=False)
    throttled = (rt_host.rt_throttling()[0] or 0) >= 0
    _run(warm, np.zeros((64, warm.layout.width)), sh.new_status(), loop_params(config, 20, throttled))
    claim = host_lock.HostClaim.acquire(host_lock.loop_cpu(config["daemon"]["cpu"]), {}, "", "maglevd card test")
    card = make_card(config)
    try:
        card.open()
        rated = None
        if getattr(card, "lib", None) is not None:
            rated = rated_samples_per_s(card.lib, card.handle, card.subdevices[0], card.channels.n_adc)
        loop = make_loop(config, card, live_switch=False)
        ring = np.zeros((min(cycles, MAX_ROWS), loop.layout.width))
        status = sh.new_status()
        features = {}

        def thread():
            features.update(rt_host.request_for_loop_thread(config["daemon"]))
            _run(loop, ring, status, loop_params(config, cycles, throttled))
        t = threading.Thread(target=thread, name="maglevd-card-test")
        t.start()
        t.join()
        errors = getattr(card, "errors", 0)
        calibration = getattr(card, "calibration", "")
    finally:
        card.close()
        claim.release()
    done = int(status[sh.CYCLES])
    rows = ring[:min(done, ring.shape[0])]
    aux = rows[:, loop.layout.aux]
    timing = rows[:, loop.layout.timing]
    return CardTest(rate, done, aux[:, 0], aux[:, 1], timing[:, 1] * 1e-3, timing[:, 0] * 1e-3,
                    int(status[sh.OVERRUNS]), errors, bool(np.all(rows[:, loop.layout.dac] == SAFE_CODE)),
                    features, rated, calibration)


def _run(loop, ring, status, params):
    loop.entry.run_realtime(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, ring,
                            loop.layout.timing.start, status, sh.new_mailbox(8), sh.new_timing(), params, timespec())


def format_card_test(r, n_adc):
    q = lambda x: tuple(float(v) for v in np.percentile(x, [50, 99])) + (float(np.max(x)),)  # noqa: E731
    lines = [f"{r.cycles} cycles at {r.rate_hz:.0f} Hz ({r.cycles / r.rate_hz:.1f} s), outputs at their safe value "
             f"{'throughout' if r.outputs_safe else 'NOT throughout'}; calibration {r.calibration}",
             f"{'per cycle (us)':22s} {'p50':>8s} {'p99':>8s} {'max':>8s}"]
    rows = [("card I/O", r.io_us)] + ([("card writes", r.write_us)] if np.any(r.write_us) else []) + \
        [("loop execution", r.exec_us), ("wake-up lateness", r.late_us)]
    for name, x in rows:
        lines.append(f"{name:22s} " + " ".join(f"{v:8.1f}" for v in q(x)))
    lines.append(f"overruns {r.overruns}, driver errors {r.errors}; loop thread: {r.features}")
    need = n_adc * r.rate_hz
    if r.rated is None:
        lines.append(f"rated AI speed: unknown (the driver has no timed command); the loop needs {need / 1e3:,.0f} kS/s")
    else:
        verdict = "enough" if r.rated >= need else "WARNING: below what the loop needs"
        lines.append(f"rated AI speed {r.rated / 1e3:,.0f} kS/s; the loop needs {n_adc} x {r.rate_hz:.0f} Hz = "
                     f"{need / 1e3:,.0f} kS/s: {verdict}")
    lines.append("the card keeps up" if r.keeps_up() else
                 "the card does NOT keep up at this rate (I/O p99 over half a period, overruns or driver errors)")
    return "\n".join(lines)
