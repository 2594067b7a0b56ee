"""All controllers behind one kernel, for the daemon's live `switch` (bumpless).

gains = [active, pending_from, per-controller gains ...]
state = [active, per-controller states ...]
in the order of controllers.table.  `step` runs the active controller.  A
switch is requested by setting gains[PENDING] = old index + 1 and
gains[ACTIVE] = new index; at the next sample the new controller inherits the
old one's common state (reference, rate filters, current-loop integrators),
runs, and its `continue_command` absorbs the difference between the old and
new commands into its integral terms, so the command continues where the old
one left off.  To or from a controller without `continue_command` (`none`)
the switch is a deliberate step.

numba cannot call into a tuple of kernels by a run-time index and stay
cacheable, so the table's kernels sit in MAX_CONTROLLERS fixed slots (the
unused ones run zero_current) and `_run` picks one by index.
"""
import numpy as np

from hal.kernel_jit import kernel_jit
from maglevd.controllers import zero_current
from maglevd.controllers.layout import COMMON_STATE
from maglevd.controllers.registry import make_arrays
from maglevd.controllers.table import CONTROLLERS, index_of

MAX_CONTROLLERS = 8
ACTIVE, PENDING = 0, 1
_G, _S = [2], [1]
for _c in CONTROLLERS:
    _G.append(_G[-1] + _c.module.GAINS.size)
    _S.append(_S[-1] + _c.module.STATE.size)
G_END, S_END = _G[-1], _S[-1]
G_BOUNDS = tuple(_G)         # controller k's gains are gains[G_BOUNDS[k]:G_BOUNDS[k + 1]]
S_BOUNDS = tuple(_S)
N_COMMON = COMMON_STATE.size
BUMPLESS = tuple(c.bumpless for c in CONTROLLERS)

if len(CONTROLLERS) > MAX_CONTROLLERS:
    raise ImportError(f"controllers.table has {len(CONTROLLERS)} rows; the bank has {MAX_CONTROLLERS} slots")
_modules = [c.module for c in CONTROLLERS] + [zero_current] * (MAX_CONTROLLERS - len(CONTROLLERS))
_step0, _step1, _step2, _step3, _step4, _step5, _step6, _step7 = (m.step for m in _modules)
_cont = [getattr(m, "continue_command", None) for m in _modules]
_cont = [c if c is not None else _cont[1] for c in _cont]            # never called: BUMPLESS is False there
_cont0, _cont1, _cont2, _cont3, _cont4, _cont5, _cont6, _cont7 = _cont


def make_bank_arrays(config, active=None):
    """(gains, state) for every controller, each from the same config."""
    gains, state = np.zeros(G_END), np.zeros(S_END)
    for k, c in enumerate(CONTROLLERS):
        g, s = make_arrays(config, c.module)
        gains[_G[k]:_G[k + 1]] = g
        state[_S[k]:_S[k + 1]] = s
    gains[ACTIVE] = index_of(config["controller"]) if active is None else active
    state[0] = gains[ACTIVE]
    return gains, state


def gains_slice(index):
    return slice(_G[index], _G[index + 1])


def state_slice(index):
    return slice(_S[index], _S[index + 1])


@kernel_jit
def _run(a, t, pose, coil_currents, gains, state, amp_volts):
    g, s = gains[G_BOUNDS[a]:G_BOUNDS[a + 1]], state[S_BOUNDS[a]:S_BOUNDS[a + 1]]
    if a == 1:
        _step1(t, pose, coil_currents, g, s, amp_volts)
    elif a == 2:
        _step2(t, pose, coil_currents, g, s, amp_volts)
    elif a == 3:
        _step3(t, pose, coil_currents, g, s, amp_volts)
    elif a == 4:
        _step4(t, pose, coil_currents, g, s, amp_volts)
    elif a == 5:
        _step5(t, pose, coil_currents, g, s, amp_volts)
    elif a == 6:
        _step6(t, pose, coil_currents, g, s, amp_volts)
    elif a == 7:
        _step7(t, pose, coil_currents, g, s, amp_volts)
    else:
        _step0(t, pose, coil_currents, g, s, amp_volts)


@kernel_jit
def _continue(a, old_state, coil_currents, gains, state, amp_volts):
    g, s = gains[G_BOUNDS[a]:G_BOUNDS[a + 1]], state[S_BOUNDS[a]:S_BOUNDS[a + 1]]
    if a == 1:
        _cont1(old_state, coil_currents, g, s, amp_volts)
    elif a == 2:
        _cont2(old_state, coil_currents, g, s, amp_volts)
    elif a == 3:
        _cont3(old_state, coil_currents, g, s, amp_volts)
    elif a == 4:
        _cont4(old_state, coil_currents, g, s, amp_volts)
    elif a == 5:
        _cont5(old_state, coil_currents, g, s, amp_volts)
    elif a == 6:
        _cont6(old_state, coil_currents, g, s, amp_volts)
    elif a == 7:
        _cont7(old_state, coil_currents, g, s, amp_volts)
    else:
        _cont0(old_state, coil_currents, g, s, amp_volts)


@kernel_jit
def step(t, pose, coil_currents, gains, state, amp_volts):
    a = int(gains[ACTIVE])
    state[0] = a
    pending = int(gains[PENDING]) - 1
    gains[PENDING] = 0.0
    if pending < 0 or pending == a or not (BUMPLESS[a] and BUMPLESS[pending]):
        _run(a, t, pose, coil_currents, gains, state, amp_volts)
        return
    old, new = S_BOUNDS[pending], S_BOUNDS[a]
    for i in range(N_COMMON):           # inherit reference, filters, current loops
        state[new + i] = state[old + i]
    _run(a, t, pose, coil_currents, gains, state, amp_volts)
    _continue(a, state[old:S_BOUNDS[pending + 1]], coil_currents, gains, state, amp_volts)
