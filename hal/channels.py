"""Channel map and scaling of the I/O card: codes <-> volts <-> SI.

ADC channel j reads volts = code * adc_lsb; its SI value is
(volts - adc_zero_v[j]) * adc_scale[j] (gap sensors: metres from the neutral
point, current monitors: amperes).  DAC channel k writes the amplifier input
voltage of coil k: code = round(volts / dac_lsb), saturated to the code range.
The conversions are numba kernels so the control loop can call them per sample.
"""
from dataclasses import dataclass

import numpy as np
from hal.kernel_jit import kernel_jit


@dataclass(frozen=True)
class ChannelMap:
    adc_names: tuple
    dac_names: tuple
    adc_bits: int
    adc_range_v: float
    dac_bits: int
    dac_range_v: float
    adc_zero_v: np.ndarray      # float64[n_adc]
    adc_scale: np.ndarray       # float64[n_adc]

    @classmethod
    def from_config(cls, hal):
        return cls(tuple(hal["adc_names"]), tuple(hal["dac_names"]), hal["adc_bits"], hal["adc_range_v"],
                   hal["dac_bits"], hal["dac_range_v"], np.array(hal["adc_zero_v"], dtype=np.float64),
                   np.array(hal["adc_scale"], dtype=np.float64))

    @property
    def n_adc(self):
        return len(self.adc_names)

    @property
    def n_dac(self):
        return len(self.dac_names)

    @property
    def adc_lsb_v(self):
        return self.adc_range_v / 2 ** (self.adc_bits - 1)

    @property
    def dac_lsb_v(self):
        return self.dac_range_v / 2 ** (self.dac_bits - 1)

    def converter(self):
        """float64[6] for the kernels: adc lsb, min, max code; dac lsb, min, max code."""
        return np.array([self.adc_lsb_v, -2.0 ** (self.adc_bits - 1), 2.0 ** (self.adc_bits - 1) - 1,
                         self.dac_lsb_v, -2.0 ** (self.dac_bits - 1), 2.0 ** (self.dac_bits - 1) - 1])


# indices into ChannelMap.converter()
ADC_LSB, ADC_MIN, ADC_MAX, DAC_LSB, DAC_MIN, DAC_MAX = range(6)


@kernel_jit
def volts_to_code(volts, lsb, code_min, code_max):
    """Nearest converter code for a voltage, saturated to the code range."""
    c = np.floor(volts / lsb + 0.5)
    if c < code_min:
        return int(code_min)
    if c > code_max:
        return int(code_max)
    return int(c)


@kernel_jit
def adc_codes_to_si(codes, conv, zero_v, scale, si):
    """SI values of the ADC channels from their codes."""
    lsb = conv[ADC_LSB]
    for j in range(codes.shape[0]):
        si[j] = (codes[j] * lsb - zero_v[j]) * scale[j]


@kernel_jit
def volts_to_dac_codes(volts, conv, codes):
    """DAC codes for the amplifier input voltages."""
    for k in range(volts.shape[0]):
        codes[k] = volts_to_code(volts[k], conv[DAC_LSB], conv[DAC_MIN], conv[DAC_MAX])
