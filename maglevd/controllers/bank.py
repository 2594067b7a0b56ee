"""All controllers behind one kernel, for the daemon's live `switch` (bumpless).

gains = [active, pending_from, per-controller gains ...]
state = [active, per-controller states ...]
`step` runs the active controller.  A switch is requested by setting
gains[PENDING] = old index + 1 and gains[ACTIVE] = new index; at the next
sample the new controller inherits the old one's shared state (reference,
rate filters, current-loop integrators), runs, and the difference between
the old and new commands is absorbed into the new controller's integral
terms (PID integrators, adaptive v_hat), so its command continues where the
old one left off.  Switching to `none` is a deliberate step to zero volts.
"""
import numpy as np
from numba import njit

from maglevd.controllers import adaptive, pid_kinematic, pid_naive, zero_current
from maglevd.controllers.adaptive_law import EST_LATERAL, EST_V
from maglevd.controllers.layout import COMMON_STATE
from maglevd.controllers.registry import make_arrays
from maglevd.controllers.stages import S_I_CMD, S_U, finish_currents, finish_modal

MODULES = (zero_current, pid_kinematic, pid_naive, adaptive)
NAMES = ("none", "pid_kinematic", "pid_naive", "adaptive")
ACTIVE, PENDING = 0, 1
_G, _S = [2], [1]
for _m in MODULES:
    _G.append(_G[-1] + _m.GAINS.size)
    _S.append(_S[-1] + _m.STATE.size)
G0, G1, G2, G3, G_END = _G
S0, S1, S2, S3, S_END = _S
G_BOUNDS = tuple(_G)         # controller k's gains are gains[G_BOUNDS[k]:G_BOUNDS[k + 1]]
S_BOUNDS = tuple(_S)
N_COMMON = COMMON_STATE.size


def index_of(config):
    """Bank index of the configured controller."""
    kind = config["controller"]["type"]
    if kind == "pid":
        return NAMES.index("pid_" + config["controller"]["partition"])
    return NAMES.index(kind)


def make_bank_arrays(config, active=None):
    """(gains, state) for every controller, each from the same config."""
    gains, state = np.zeros(G_END), np.zeros(S_END)
    for k, module in enumerate(MODULES):
        g, s = make_arrays(config, module)
        gains[_G[k]:_G[k + 1]] = g
        state[_S[k]:_S[k + 1]] = s
    gains[ACTIVE] = index_of(config) if active is None else active
    state[0] = gains[ACTIVE]
    return gains, state


def gains_slice(index):
    return slice(_G[index], _G[index + 1])


def state_slice(index):
    return slice(_S[index], _S[index + 1])


@njit(cache=True, nogil=True)
def _run(a, t, pose, coil_currents, gains, state, amp_volts):
    if a == 1:
        pid_kinematic.step(t, pose, coil_currents, gains[G1:G2], state[S1:S2], amp_volts)
    elif a == 2:
        pid_naive.step(t, pose, coil_currents, gains[G2:G3], state[S2:S3], amp_volts)
    elif a == 3:
        adaptive.step(t, pose, coil_currents, gains[G3:G_END], state[S3:S_END], amp_volts)
    else:
        zero_current.step(t, pose, coil_currents, gains[G0:G1], state[S0:S1], amp_volts)


@njit(cache=True, nogil=True)
def step(t, pose, coil_currents, gains, state, amp_volts):
    a = int(gains[ACTIVE])
    state[0] = a
    pending = int(gains[PENDING]) - 1
    if pending < 0 or pending == a:
        gains[PENDING] = 0.0
        _run(a, t, pose, coil_currents, gains, state, amp_volts)
        return
    gains[PENDING] = 0.0
    old, new, new_end = S_BOUNDS[pending], S_BOUNDS[a], S_BOUNDS[a + 1]
    if a == 0 or pending == 0:          # to or from open loop: no command to continue
        _run(a, t, pose, coil_currents, gains, state, amp_volts)
        return
    for i in range(N_COMMON):           # inherit reference, filters, current loops
        state[new + i] = state[old + i]
    _run(a, t, pose, coil_currents, gains, state, amp_volts)
    ng = gains[G_BOUNDS[a]:G_BOUNDS[a + 1]]
    if a == 2:                          # naive: continue the old coil current commands
        for k in range(5):
            di = state[old + S_I_CMD + k] - state[new + S_I_CMD + k]
            for j in range(5):
                if pid_naive.PAIRING[j] == k:
                    state[new + pid_naive.S_INTEGRATOR + j] += di
            state[new + S_I_CMD + k] += di
        finish_currents(coil_currents, ng, state[new:new_end], amp_volts)
        return
    for d in range(5):                  # modal controllers: continue the old modal command
        du = state[old + S_U + d] - state[new + S_U + d]
        if a == 1:
            state[new + pid_kinematic.S_INTEGRATOR + d] += du
        else:                            # adaptive: u = ... - v_hat
            k = EST_LATERAL + 3 * d + 2 if d < 2 else EST_V + d - 2
            state[new + adaptive.S_EST + k] -= du
        state[new + S_U + d] += du
    finish_modal(coil_currents, ng, state[new:new_end], amp_volts)
