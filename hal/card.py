"""The I/O card interface the control loop uses (cf. ros2_control's SystemInterface).

A card is lifecycle in Python (``open``, ``close``) plus three per-sample
kernels compiled with numba, called from inside the compiled loop:

    read_adc(device, t, adc_codes, aux)   sample every ADC channel at time t (s)
    write_dac(device, t, dac_codes)       latch the DAC outputs at time t
    safe_output(device, t)                drive every output to its safe value (0 V)

``device`` is the tuple of arrays the backend keeps its state in; ``aux`` is
a float64 array of backend diagnostics logged beside each sample (the sim
backend puts the true pose there; a real card may leave it empty).  The loop
receives the kernels as arguments, so a new backend is a new subclass and
never a change to the loop.
"""
from abc import ABC, abstractmethod

from hal.channels import ChannelMap


class Card(ABC):
    #: numba dispatchers implementing the per-sample calls, set by subclasses
    #: as staticmethod(...) so that card.read_adc is the dispatcher itself
    read_adc = None
    write_dac = None
    safe_output = None
    #: number of aux values read_adc fills
    n_aux = 0
    aux_names: tuple = ()

    def __init__(self, channels: ChannelMap):
        self.channels = channels
        self.device = None

    @abstractmethod
    def open(self):
        """Acquire the card and make ``self.device``; outputs start safe."""

    def close(self):
        """Drive the outputs safe and release the card."""
        self.device = None

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
