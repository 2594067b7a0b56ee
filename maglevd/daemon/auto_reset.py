"""The opt-in automatic reset (`safety.auto_reset`): re-arm after a transient
cause, such as a burst of overruns from a host stall, without an operator.

Only causes in TRANSIENT qualify (a sensor or coil fault always waits for a
person); at most `max_resets` within `window_s`, each `holdoff_s` after the
fault latched; every one is logged as an `auto_reset` event.
"""
import time

TRANSIENT = ("overruns",)


class AutoReset:
    def __init__(self, config, now=time.monotonic):
        a = config["safety"]["auto_reset"]
        self.enabled, self.max_resets = a["enabled"], a["max_resets"]
        self.window_s, self.holdoff_s = a["window_s"], a["holdoff_s"]
        self.now = now
        self.history = []                   # times of the resets done
        self._fault_since = None

    def due(self, fault):
        """Whether to reset now, given the latched fault ({cause, ...} or None)."""
        if not self.enabled or fault is None or fault["cause"] not in TRANSIENT:
            self._fault_since = None
            return False
        t = self.now()
        if self._fault_since is None:
            self._fault_since = t
        self.history = [h for h in self.history if t - h < self.window_s]
        return t - self._fault_since >= self.holdoff_s and len(self.history) < self.max_resets

    def done(self):
        self.history.append(self.now())
        self._fault_since = None
