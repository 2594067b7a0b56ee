"""A Comedi multifunction card (NI M/X-series, Advantech PCI-171x, ...) as the loop's card.

Lifecycle in Python (``open``: find and check the subdevices, channels, maxdata
and ranges against the config, outputs safe before anything else; ``close``:
outputs safe again), and per-sample kernels that call comedilib's
``comedi_do_insnlist`` from inside the compiled loop, one call per cycle:

    hal.comedi.output_timing: next_sample   one insnlist per cycle: the 5 DAC
        writes of the previous cycle's codes, then the 10 ADC reads.  The outputs
        a cycle computes are latched at the start of the next one: a fixed delay
        of one period, free of the controller's execution jitter.
    hal.comedi.output_timing: immediate     two insnlists per cycle (the reads, then
        the writes as soon as they are computed): the computation delay only.

Codes: Comedi's unsigned 0..maxdata are offset binary, the loop's are signed
(hal.channels): code = raw - 2**(bits-1).  Where comedilib has a software
calibration for a channel (NI M-series: ``comedi_soft_calibrate`` writes it,
``comedi_get_softcal_converter`` reads it), raw <-> volts goes through its
polynomial instead.
"""
from collections import namedtuple

import numpy as np
from numba import types

from hal.kernel_jit import kernel_jit

from hal import comedi_lib as cl
from hal.card import Card
from hal.channels import ADC_LSB, ADC_MAX, ADC_MIN, DAC_LSB, ChannelMap, volts_to_code
from hal.comedi_check import Plan, check_card, open_devices, softcal_poly
from hal.comedi_lib import ComediError
from hal.rt_clock import monotonic_ns

# comedilib, called by symbol name from compiled code (resolved when the code is
# loaded, after ComediCard.open() loaded the library: the kernels stay cacheable)
_do_insnlist = types.ExternalFunction("comedi_do_insnlist", types.int32(types.intp, types.intp))
_comedi_errno = types.ExternalFunction("comedi_errno", types.int32())

ComediDevice = namedtuple("ComediDevice", (
    "handle",      # intp[2]     comedi_t * of the input card and of the output card (the same one, or
                   #             hal.comedi.ao_device)
    "lists",       # intp[5]     addresses of the insnlists: cycle, cycle's writes, read, write, safe
    "n_insns",     # int64[5]    their lengths (0: not used)
    "list_card",   # int64[5]    the card each is sent to (index into handle)
    "data",        # uint32[n_dac + n_adc]  the insns' data: DAC raw codes, then ADC raw codes
    "safe_raw",    # uint32[n_dac]          the DAC raw codes of the safe value (0 V)
    "adc_cal",     # float64[n_adc, 6]      per channel: 4 coefficients, origin, order (-1: offset binary)
    "dac_cal",     # float64[n_dac, 6]
    "conv",        # float64[6]  converter scaling (hal.channels)
    "raw",         # int64[4]    ADC offset, ADC maxdata, DAC offset, DAC maxdata
    "mode",        # int64[4]    output timing (0 next_sample, 1 immediate), dry run, errors, last errno
    "io_ns",       # int64[2]    the last write insnlist's time (immediate), scratch
    "ts",          # int64[2]    scratch timespec
))
CYCLE, CYCLE_WRITES, READ, WRITE, SAFE = range(5)
M_TIMING, M_DRY, M_ERRORS, M_ERRNO = range(4)
NEXT_SAMPLE = 0                  # mode[M_TIMING]: OUTPUT_TIMINGS.index(hal.comedi.output_timing)
OUTPUT_TIMINGS = ("next_sample", "immediate")
EIO = 5
# what read_adc logs beside each sample (on /card/io)
IO_FIELDS = (("io_us", 1), ("write_us", 1), ("errors", 1))


@kernel_jit
def _run(dev, which):
    """One comedi_do_insnlist; 0, or the driver's errno when it did not run them all."""
    if dev.mode[M_DRY] != 0 or dev.n_insns[which] == 0:     # warm-up: the kernels' types, not the card
        return 0
    rc = _do_insnlist(dev.handle[dev.list_card[which]], dev.lists[which])
    if rc == dev.n_insns[which]:
        return 0
    e = _comedi_errno()
    dev.mode[M_ERRORS] += 1
    dev.mode[M_ERRNO] = e
    return e if e > 0 else EIO


@kernel_jit
def comedi_read_adc(dev, t, adc_codes, aux):
    """The cycle's insnlist (next_sample: the held DAC writes, then the reads; two lists
    when the outputs are on a second card), then raw -> signed codes; returns 0 or
    the driver's errno."""
    n_dac = dev.safe_raw.shape[0]
    t0 = monotonic_ns(dev.ts)
    if dev.mode[M_TIMING] == NEXT_SAMPLE:
        err = _run(dev, CYCLE_WRITES)            # outputs on their own card (hal.comedi.ao_device)
        if err == 0:
            err = _run(dev, CYCLE)
    else:
        err = _run(dev, READ)
    aux[0] = (monotonic_ns(dev.ts) - t0) * 1e-3
    aux[1] = dev.io_ns[0] * 1e-3
    aux[2] = dev.mode[M_ERRORS]
    if err != 0:
        return err
    conv = dev.conv
    for j in range(adc_codes.shape[0]):
        raw = dev.data[n_dac + j]
        if dev.adc_cal[j, 5] < 0.0:
            adc_codes[j] = int(raw) - dev.raw[0]
        else:
            adc_codes[j] = volts_to_code(softcal_poly(dev.adc_cal[j], float(raw)), conv[ADC_LSB], conv[ADC_MIN], conv[ADC_MAX])
    return 0


@kernel_jit
def comedi_write_dac(dev, t, dac_codes):
    """Signed codes -> raw; next_sample: held for the next cycle's insnlist,
    immediate: written now.  Returns 0 or the driver's errno."""
    maxdata = dev.raw[3]
    for k in range(dac_codes.shape[0]):
        if dev.dac_cal[k, 5] < 0.0:
            raw = dac_codes[k] + dev.raw[2]
        else:
            raw = int(np.floor(softcal_poly(dev.dac_cal[k], dac_codes[k] * dev.conv[DAC_LSB]) + 0.5))
        dev.data[k] = min(max(raw, 0), maxdata)
    if dev.mode[M_TIMING] == NEXT_SAMPLE:
        return 0
    t0 = monotonic_ns(dev.ts)
    err = _run(dev, WRITE)
    dev.io_ns[0] = monotonic_ns(dev.ts) - t0
    return err


@kernel_jit
def comedi_safe_output(dev, t):
    """Every output to its safe value now (and held so, for next_sample)."""
    for k in range(dev.safe_raw.shape[0]):
        dev.data[k] = dev.safe_raw[k]
    return _run(dev, SAFE)


def _insnlist(records, n):
    """A struct comedi_insnlist over the first n of an array of struct comedi_insn."""
    il = np.zeros(1, dtype=cl.INSNLIST_DTYPE)
    il["n_insns"] = n
    il["insns"] = records.ctypes.data
    return il


class ComediCard(Card):
    read_adc = staticmethod(comedi_read_adc)
    write_dac = staticmethod(comedi_write_dac)
    safe_output = staticmethod(comedi_safe_output)
    aux_fields = IO_FIELDS
    aux_topic = "/card/io"
    aux_message = "maglevd.CardIo"

    def __init__(self, channels: ChannelMap, comedi):
        super().__init__(channels)
        self.settings = comedi               # the validated hal.comedi section
        self.lib = None
        self.handles = ()                    # (input card, output card): one handle twice, or two
        self.subdevices = None               # (ai, ao)
        self.calibration = "not opened"
        self._keep = ()                      # the insn arrays the lists point into

    @classmethod
    def from_config(cls, config):
        return cls(ChannelMap.from_config(config["hal"]), config["hal"]["comedi"])

    @property
    def handle(self):
        """The input card's comedi_t * (None when closed)."""
        return self.handles[0] if self.handles else None

    # -- lifecycle -----------------------------------------------------------------
    def open(self):
        """Open the card(s), check them against the config, drive the outputs safe."""
        s = self.settings
        self.lib = cl.Comedilib(s["library"])
        opened = open_devices(self.lib, s)
        try:
            self.handles = (opened[0], opened[-1])
            plan = check_card(self.lib, self.handles, self.channels, s)
            self.subdevices = (plan.ai, plan.ao)
            self.calibration = plan.calibration
            self.lib.load_for_kernels()
            self.device = self._device(plan, dry=False)
            if comedi_safe_output(self.device, 0.0) != 0:
                raise ComediError(f"hal.comedi: writing the safe value to the outputs failed: {self.lib.error()}")
        except BaseException:
            for h in opened:
                self.lib.comedi_close(h)
            self.handles = ()
            self.device = None
            raise

    def check(self):
        """Open the card(s), check them against the config, close again; nothing written."""
        self.lib = cl.Comedilib(self.settings["library"])
        opened = open_devices(self.lib, self.settings)
        try:
            check_card(self.lib, (opened[0], opened[-1]), self.channels, self.settings)
        finally:
            for h in opened:
                self.lib.comedi_close(h)

    def open_for_warm_up(self):
        """A device of the same types whose kernels never call the card: the loop
        is compiled or loaded from the cache without touching the outputs."""
        self.lib = cl.Comedilib(self.settings["library"])
        self.lib.load_for_kernels()
        n_adc, n_dac = self.channels.n_adc, self.channels.n_dac
        plan = Plan(0, 0, [0] * n_adc, [0] * n_dac, 2 ** 16 - 1, 2 ** 12 - 1, np.full((n_adc, 6), -1.0),
                    np.full((n_dac, 6), -1.0), "dry run", [0] * n_dac)
        self.handles = ()
        self.device = self._device(plan, dry=True)

    def close(self):
        """Outputs safe, then release the card(s)."""
        if self.handles:
            try:
                if self.device is not None:
                    comedi_safe_output(self.device, 0.0)
            finally:
                for h in sorted(set(self.handles), key=self.handles.index):
                    self.lib.comedi_close(h)
                self.handles = ()
        self.device = None

    # -- the device arrays -----------------------------------------------------------
    def _device(self, plan, dry):
        ch, s = self.channels, self.settings
        n_adc, n_dac = ch.n_adc, ch.n_dac
        data = np.zeros(n_dac + n_adc, dtype=np.uint32)
        safe_raw = np.array(plan.safe_raw, dtype=np.uint32)
        data[:n_dac] = safe_raw
        safe_data = safe_raw.copy()

        def insns(kinds):
            rec = np.zeros(max(len(kinds), 1), dtype=cl.INSN_DTYPE)
            for i, (insn, subdev, chanspec, buf, at) in enumerate(kinds):
                rec[i]["insn"], rec[i]["n"], rec[i]["subdev"], rec[i]["chanspec"] = insn, 1, subdev, chanspec
                rec[i]["data"] = buf.ctypes.data + 4 * at
            return rec, len(kinds)
        writes = [(cl.INSN_WRITE, plan.ao, plan.ao_specs[k], data, k) for k in range(n_dac)]
        reads = [(cl.INSN_READ, plan.ai, plan.ai_specs[j], data, n_dac + j) for j in range(n_adc)]
        safe = [(cl.INSN_WRITE, plan.ao, plan.ao_specs[k], safe_data, k) for k in range(n_dac)]
        two_cards = len(set(self.handles)) == 2
        # CYCLE, CYCLE_WRITES, READ, WRITE, SAFE (one card: the cycle's writes lead its one list)
        built = [insns(reads if two_cards else writes + reads), insns(writes if two_cards else []), insns(reads),
                 insns(writes), insns(safe)]
        cards = [0, 1, 0, 1, 1]
        lists = [_insnlist(rec, n) for rec, n in built]
        self._keep = (built, lists, safe_data)
        ai_bits, ao_bits = ch.adc_bits, ch.dac_bits
        handles = self.handles or (0, 0)
        return ComediDevice(
            handle=np.array(handles, dtype=np.intp),
            lists=np.array([il.ctypes.data for il in lists], dtype=np.intp),
            n_insns=np.array([n for _, n in built], dtype=np.int64),
            list_card=np.array(cards, dtype=np.int64),
            data=data, safe_raw=safe_raw, adc_cal=plan.adc_cal, dac_cal=plan.dac_cal, conv=ch.converter(),
            raw=np.array([2 ** (ai_bits - 1), plan.ai_maxdata, 2 ** (ao_bits - 1), plan.ao_maxdata], dtype=np.int64),
            mode=np.array([OUTPUT_TIMINGS.index(s["output_timing"]), 1 if dry else 0, 0, 0], dtype=np.int64),
            io_ns=np.zeros(2, dtype=np.int64), ts=np.zeros(2, dtype=np.int64))

    @property
    def errors(self):
        """How many insnlist calls the driver refused since open."""
        return 0 if self.device is None else int(self.device.mode[M_ERRORS])
