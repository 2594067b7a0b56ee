"""Named fields of the flat float64/int64 arrays the compiled loop shares.

A kernel indexes its arrays with module-level integer constants taken from a
layout (numba freezes them into the compiled code, so a name costs nothing);
Python fills the arrays by name, and the logger names logged fields by the
same layout.  Used for the controllers' gains and state, the safety monitor's
limits and state, and the loop's status and params (maglevd.rt.shared).
Adding a field is one line; no offset is ever numbered by hand.
"""


class ArrayLayout:
    def __init__(self, fields):
        self.fields = tuple(fields)            # (name, count)
        self._offsets = {}
        off = 0
        for name, count in self.fields:
            if name in self._offsets:
                raise ValueError(f"duplicate field {name}")
            self._offsets[name] = (off, count)
            off += count
        self.size = off

    def offset(self, name):
        return self._offsets[name][0]

    def count(self, name):
        return self._offsets[name][1]

    def slice(self, name):
        off, count = self._offsets[name]
        return slice(off, off + count)

    def extend(self, fields):
        return ArrayLayout(self.fields + tuple(fields))

    def names(self):
        return [name for name, _ in self.fields]

    def offsets(self, *names):
        """The offsets of several fields, for module-level constants."""
        return tuple(self.offset(n) for n in names)

    def new(self, dtype=float):
        import numpy as np
        return np.zeros(self.size, dtype=dtype)
