"""The I/O card's config section: ``hal:`` (backend, converter resolution and ranges, channel names, scaling)."""
from hal.backends import BACKENDS
from maglevd.config.param import Param, _pos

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
    },
}
