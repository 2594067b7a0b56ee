"""Column layout of one loop sample, as the loop writes it into float64 rows.

    t, seq, adc[n_adc], dac[n_dac], pose[5], i[5], aux[n_aux], ctrl[n_ctrl],
    timing[3] (wake-up lateness, execution time in ns, filled by the real-time loop;
               the safety monitor's latched fault code)
Codes are exact integers in float64.  The logger turns rows into
/maglev/sample, /sim/truth (from aux) and /maglev/controller (the controller's
state after the sample) messages.
"""
from dataclasses import dataclass

T, SEQ = 0, 1


@dataclass(frozen=True)
class LoggedController:
    """A controller whose state the row's ctrl block carries, and the log records."""
    name: str            # topic /maglev/controller/<name>
    state_layout: object
    offset: int = 0      # where its state starts in the row's ctrl block
    index: int = 0       # the bank index that selects it (when active_col is set)


class RowLayout:
    def __init__(self, n_adc, n_dac, n_aux, n_ctrl):
        self.adc = slice(2, 2 + n_adc)
        self.dac = slice(self.adc.stop, self.adc.stop + n_dac)
        self.pose = slice(self.dac.stop, self.dac.stop + 5)
        self.i = slice(self.pose.stop, self.pose.stop + 5)
        self.aux = slice(self.i.stop, self.i.stop + n_aux)
        self.ctrl = slice(self.aux.stop, self.aux.stop + n_ctrl)
        self.timing = slice(self.ctrl.stop, self.ctrl.stop + 3)
        self.fault = self.ctrl.stop + 2
        self.width = self.timing.stop
