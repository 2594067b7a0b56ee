"""Named fields of a controller's flat gain and state arrays.

A kernel indexes its arrays with module-level integer constants taken from a
layout (frozen into the compiled code); Python fills the gain array from the
config by name, and the logger names the logged state fields by the same
layout.  Every controller with current loops starts with the common fields.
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


# gains every current-commanding controller has (SI; modal units are paper 000's u)
COMMON_GAINS = ArrayLayout([
    ("dt", 1),                  # s, loop period
    ("vel_w", 1),               # rad/s, velocity filter natural frequency
    ("vel_zeta", 1),            # velocity filter damping
    ("cur_kp", 5),              # V/A, current loop proportional gain per coil
    ("cur_ki", 5),              # V/(A s), current loop integral gain
    ("cur_ff", 5),              # V/A, current feedforward (R / K_A)
    ("v_clamp", 1),             # V, amplifier input limit
    ("i_max", 5),               # A, current command limit per coil
    ("ref", 5),                 # reference pose (m, rad)
    ("exc", 7),                 # excitation: dof, kind, amplitude, f0, f1, start, duration
])

# state every current-commanding controller has
COMMON_STATE = ArrayLayout([
    ("pose_f", 5),              # velocity filter position state
    ("vel", 5),                 # estimated pose rates
    ("ref", 5),                 # reference pose this sample
    ("u", 5),                   # modal command (paper 000 u1..u5, A)
    ("i_cmd", 5),               # coil current commands (A)
    ("cur_int", 5),             # current loop integrators (V)
    ("started", 1),             # 1 once the filters are initialised
])
