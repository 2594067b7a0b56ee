"""The I/O card's config section: ``hal:`` (backend, converter resolution and ranges, channel
names, scaling; ``hal.comedi``: the Comedi card's device, subdevices and channel wiring)."""
from hal.backends import BACKENDS
from maglevd.config.param import Param, _pos

AREF_CHOICES = ("ground", "common", "diff", "other")

COMEDI = {
    "device": Param("/dev/comedi0", "str", "", "the card's device file"),
    "ao_device": Param("", "str", "", "the outputs' card when it is another one (an NI M-series board has 4 "
                       "analog outputs, the stage needs 5: e.g. a PCI-6733 beside a PCI-6259); \"\": hal.comedi.device"),
    "library": Param("libcomedi.so.0", "str", "", "comedilib to load: a soname (the system's, Debian libcomedi0) "
                     "or a path"),
    "ai_subdevice": Param(-1, "int", "", "analog-input subdevice; -1: the card's first", min=-1),
    "ao_subdevice": Param(-1, "int", "", "analog-output subdevice; -1: the card's first", min=-1),
    "ai_channels": Param(list(range(10)), "ints", "", "the card's input channel for each of hal.adc_names",
                         length=10, min=0),
    "ai_ranges": Param([-1] * 10, "ints", "", "range index per input; -1: the card's +-hal.adc_range_v range",
                       length=10, min=-1),
    "ai_arefs": Param(["diff"] * 10, "strs", "", "analog reference per input", length=10, choices=AREF_CHOICES),
    "ao_channels": Param(list(range(5)), "ints", "", "the card's output channel for each of hal.dac_names",
                         length=5, min=0),
    "ao_ranges": Param([-1] * 5, "ints", "", "range index per output; -1: the card's +-hal.dac_range_v range",
                       length=5, min=-1),
    "ao_arefs": Param(["ground"] * 5, "strs", "", "analog reference per output", length=5, choices=AREF_CHOICES),
    "output_timing": Param("next_sample", "str", "", "next_sample: one insnlist a cycle (the previous cycle's "
                           "writes, then the reads; a fixed one-period output delay); immediate: the writes in "
                           "their own insnlist as soon as they are computed", choices=("next_sample", "immediate")),
    "calibration": Param("auto", "str", "", "auto: comedilib's software calibration where the card has one "
                         "(NI M-series, after comedi_soft_calibrate); none: offset binary codes",
                         choices=("auto", "none")),
}

SECTIONS = {
    "hal": {
        "backend": Param("sim", "str", "", "I/O card backend", choices=tuple(BACKENDS)),
        "adc_bits": Param(16, "int", "bit", "ADC resolution", min=8, max=24),
        "adc_range_v": _pos(10.0, "V", "ADC input range is +-adc_range_v"),
        "dac_bits": Param(12, "int", "bit", "DAC resolution", min=8, max=24),
        "dac_range_v": _pos(10.0, "V", "DAC output range is +-dac_range_v"),
        "adc_names": Param(["gap1", "gap2", "gap3", "gap4", "gap5", "i_I1", "i_I2", "i_IA", "i_IC", "i_ID"],
                           "strs", "", "ADC channel names", length=10),
        "adc_zero_v": Param([1.0] * 5 + [0.0] * 5, "floats", "V",
                            "ADC volts that mean zero of the SI quantity (gap sensors: the nominal 1 mm gap)", length=10),
        "adc_scale": Param([1.0e-3] * 5 + [1.0] * 5, "floats", "SI/V",
                           "SI units per volt above adc_zero_v (gap sensors m/V, current monitors A/V)", length=10),
        "dac_names": Param(["I1", "I2", "IA", "IC", "ID"], "strs", "", "DAC channel names (amplifier inputs)", length=5),
        "card_watchdog_ms": Param(5.0, "float", "ms", "the card drives its outputs to 0 V when the loop has not "
                                  "written for this long (a stalled loop must not hold a coil at full voltage); "
                                  "0 = off", min=0.0),
        "comedi": COMEDI,
    },
}
