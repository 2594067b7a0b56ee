"""The I/O card interface the control loop uses (cf. ros2_control's SystemInterface).

A card is lifecycle in Python (``open``, ``close``) plus three per-sample
kernels compiled with numba, called from inside the compiled loop:

    read_adc(device, t, adc_codes, aux)   sample every ADC channel at time t (s)
    write_dac(device, t, dac_codes)       latch the DAC outputs at time t
    safe_output(device, t)                drive every output to its safe value (0 V)

Each returns 0, or the driver's error number when the card refused the I/O: the
loop then latches the ``card_io`` fault and writes the safe state.

``device`` is the tuple (or namedtuple) of arrays the backend keeps its state
in; ``aux`` is a float64 array of backend diagnostics logged beside each
sample.  A card describes its aux values itself: ``aux_fields`` names them
(name, count), and they are logged on ``aux_topic`` as the protobuf message
``aux_message`` (the sim backend: the true pose on /sim/truth; a card without
aux values logs no such channel).  The loop receives the kernels as
arguments, so a new backend is a new subclass and never a change to the loop.
"""
from abc import ABC, abstractmethod

from hal.channels import ChannelMap


class Card(ABC):
    #: numba dispatchers implementing the per-sample calls, set by subclasses
    #: as staticmethod(...) so that card.read_adc is the dispatcher itself
    read_adc = None
    write_dac = None
    safe_output = None
    #: the aux values read_adc fills, as (name, count), and where they are logged
    aux_fields: tuple = ()
    aux_topic: str | None = None
    aux_message: str = ""

    def __init__(self, channels: ChannelMap):
        self.channels = channels
        self.device = None

    @classmethod
    def aux_size(cls):
        """How many aux values read_adc fills."""
        return sum(count for _, count in cls.aux_fields)

    @property
    def n_aux(self):
        return self.aux_size()

    @property
    def output_timeout_s(self):
        """After this long without a write the card drives its outputs to 0 V by
        itself (the safety monitor's coil model must know); 0: it holds its last
        output, as a Comedi card does."""
        return 0.0

    @classmethod
    def from_config(cls, config):
        """The card a validated maglevd config describes, not yet opened."""
        return cls(ChannelMap.from_config(config["hal"]))

    @abstractmethod
    def open(self):
        """Acquire the card and make ``self.device``; outputs start safe."""

    def check(self):
        """Raise (one line, for the user) if the card cannot be opened as configured;
        nothing is written to it.  The daemon asks before its warm-up, so a missing
        card is reported in a second, not after the compile."""

    def open_for_warm_up(self):
        """Make a ``self.device`` of the real types for compiling the loop before it is
        armed.  The sim card is its own throwaway; a hardware card overrides this
        so that warm-up never touches its outputs."""
        self.open()

    def close(self):
        """Drive the outputs safe and release the card."""
        self.device = None

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
