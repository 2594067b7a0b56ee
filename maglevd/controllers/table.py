"""The controllers maglevd knows: one row each.  The bank (live switch), the
registry (config -> kernel), the names `maglevd switch` accepts and the
schema's choices for `controller.type` / `controller.partition` all derive
from this table; adding a controller is one module plus one row.

A controller module provides (see zero_current.py for the smallest):
    GAINS, STATE        ArrayLayouts of its flat gain and state arrays
    fill_gains(config, gains)                       gains from the validated config
    step(t, pose, coil_currents, gains, state, amp_volts)        the numba kernel
and optionally
    init_state(gains, state)                        initial state (else zeros)
    continue_command(old_state, coil_currents, gains, state, amp_volts)
        the bumpless-switch kernel: after its first step, absorb the step
        between the old controller's command and its own into its integral
        terms.  A controller with it must start its GAINS and STATE with the
        common fields (controllers.layout), which it inherits on a switch.
"""
import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Controller:
    name: str                 # bank name; its state is logged on /maglev/controller/<name>
    module_name: str          # imported when first used: the config and the CLI need no numba
    selected_by: dict         # the controller.* settings that pick it
    aliases: tuple = ()       # further names `maglevd switch` accepts
    logged: bool = True       # its state goes to the log
    # its own share of a ramp spent accelerating from rest, per DOF, where
    # controller.reference_acceleration is null (registry.reference_accelerations);
    # here, not in its module, so the config's checks read it without numba
    reference_acceleration: dict = None

    @property
    def module(self):
        return importlib.import_module(self.module_name)

    @property
    def bumpless(self):
        return hasattr(self.module, "continue_command")


CONTROLLERS = (
    Controller("none", "maglevd.controllers.zero_current", {"type": "none"}, logged=False),
    Controller("pid_kinematic", "maglevd.controllers.pid_kinematic", {"type": "pid", "partition": "kinematic"},
               ("kinematic",), reference_acceleration={"Z": 0.2}),      # why: pid_kinematic.REFERENCE_RATE
    Controller("pid_naive", "maglevd.controllers.pid_naive", {"type": "pid", "partition": "naive"}, ("naive",)),
    Controller("adaptive", "maglevd.controllers.adaptive", {"type": "adaptive"}),
)
NAMES = tuple(c.name for c in CONTROLLERS)


def choices(key):
    """The values of `controller.<key>` that select some controller, in table order."""
    out = []
    for c in CONTROLLERS:
        v = c.selected_by.get(key)
        if v is not None and v not in out:
            out.append(v)
    return tuple(out)


def index_of(controller_config):
    """Table index of the controller a `controller:` config section selects."""
    for k, c in enumerate(CONTROLLERS):
        if all(controller_config.get(key) == value for key, value in c.selected_by.items()):
            return k
    raise ValueError(f"controller.type: no controller is selected by {controller_config.get('type')!r}")


def switch_names():
    """Every name `maglevd switch` accepts: table names, aliases and the types."""
    names = list(NAMES)
    for c in CONTROLLERS:
        names += [a for a in c.aliases + (c.selected_by["type"],) if a not in names]
    return tuple(names)


def resolve(name, controller_config):
    """Table index for a switch name; a bare type (`pid`) keeps the configured
    settings of the others (its partition).  None for an unknown name."""
    for k, c in enumerate(CONTROLLERS):
        if name == c.name or name in c.aliases:
            return k
    if name in choices("type"):
        return index_of(dict(controller_config, type=name))
    return None
