"""Per-cycle cost of the card kernels: the Comedi backend against the fake libcomedi
(the call path's own overhead: no driver, no ioctl behind it) beside the sim card,
in one run, and the two ways compiled code can call comedilib.

    python scripts/bench_card.py [--cycles N]

Rows (us per cycle, p50 / p99 over N cycles, each a read_adc + write_dac pair as the
loop makes it):
  sim card                 the simulated stage: the plant's RK4 substeps are its I/O
  comedi, next_sample      one insnlist per cycle (15 insns) through ExternalFunction
  comedi, immediate        two insnlists per cycle
  insnlist: ExternalFunction   one comedi_do_insnlist call, by symbol (cacheable; what the backend uses)
  insnlist: ctypes pointer     the same call through a ctypes function object (address baked in: not cacheable)
"""
import argparse
import ctypes
import os
import subprocess
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from numba import njit  # noqa: E402

from hal.rt_clock import monotonic_ns  # noqa: E402

CARD = """driver ni_pcimio
board pci-6259
subdevice ai 32 65535 -10 10
subdevice ao 4 65535 -10 10
subdevice ao 8 4095 -10 10
""" + "".join(f"loop 2 {k} 0 {5 + k}\n" for k in range(5))


def make_timer(read_adc, write_dac):
    @njit(nogil=True)
    def time_cycles(dev, adc, aux, dac, ts, out):
        for k in range(out.shape[0]):
            t0 = monotonic_ns(ts)
            read_adc(dev, k * 5e-5, adc, aux)
            write_dac(dev, k * 5e-5, dac)
            out[k] = monotonic_ns(ts) - t0
    return time_cycles


def make_call_timer(call):
    @njit(nogil=True)
    def time_calls(handle, il, ts, out):
        for k in range(out.shape[0]):
            t0 = monotonic_ns(ts)
            call(handle, il)
            out[k] = monotonic_ns(ts) - t0
    return time_calls


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=200_000)
    a = ap.parse_args()
    from hal.backends import make_card
    from hal.comedi_card import CYCLE, _do_insnlist
    from maglevd.config.loader import load
    d = tempfile.mkdtemp()
    lib = os.path.join(d, "libfakecomedi.so")
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", lib, os.path.join(REPO, "tests", "fake_comedi",
                                                                            "fake_comedi.c"), "-lm"], check=True)
    card_file = os.path.join(d, "card.txt")
    with open(card_file, "w") as f:
        f.write(CARD)
    ts = np.zeros(2, np.int64)
    rows = []

    def run(name, card):
        timer = make_timer(card.read_adc, card.write_dac)
        adc, aux = np.zeros(card.channels.n_adc, np.int32), np.zeros(card.n_aux)
        dac = np.arange(card.channels.n_dac, dtype=np.int32)
        out = np.zeros(a.cycles, np.int64)
        timer(card.device, adc, aux, dac, ts, out[:100])            # compile
        timer(card.device, adc, aux, dac, ts, out)
        rows.append((name, out))

    sim = make_card(load(os.path.join(REPO, "configs", "default.yaml")))
    sim.open()
    run("sim card", sim)
    cards = {}
    for timing in ("next_sample", "immediate"):
        c = make_card(load(None, ["hal.backend=comedi", f"hal.comedi.device={card_file}", f"hal.comedi.library={lib}",
                                  "hal.comedi.ao_subdevice=2", f"hal.comedi.output_timing={timing}"]))
        c.open()
        run(f"comedi, {timing}", c)
        cards[timing] = c
    dev = cards["next_sample"].device
    handle, il = int(dev.handle[0]), int(dev.lists[CYCLE])

    @njit(nogil=True)
    def by_symbol(h, lst):
        return _do_insnlist(h, lst)
    fn = ctypes.CDLL(lib).comedi_do_insnlist
    fn.argtypes, fn.restype = [ctypes.c_ssize_t, ctypes.c_ssize_t], ctypes.c_int
    for name, call in (("insnlist: ExternalFunction", by_symbol), ("insnlist: ctypes pointer", fn)):
        timer = make_call_timer(call)
        out = np.zeros(a.cycles, np.int64)
        timer(handle, il, ts, out[:100])
        timer(handle, il, ts, out)
        rows.append((name, out))
    for c in cards.values():
        c.close()
    print(f"{a.cycles} cycles each, one process, this machine (us; the fake has no driver behind it)")
    print(f"{'':30s} {'p50':>7s} {'p99':>7s} {'p99.9':>7s}")
    for name, out in rows:
        p = np.percentile(out, [50, 99, 99.9]) * 1e-3
        print(f"{name:30s} {p[0]:7.2f} {p[1]:7.2f} {p[2]:7.2f}")


if __name__ == "__main__":
    main()
