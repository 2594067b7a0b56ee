"""`controller.type: adaptive` — paper 000's adaptive controller (adaptive_law)
between the shared stages: reference and pose rates, then the modal command
through eq. 3.1-3.2 to the current loops."""
import math

from hal.kernel_jit import kernel_jit

from maglevd.controllers.adaptive_law import EST_LATERAL, EST_V, ESTIMATE_NAMES, N_EST, N_LAW, adaptive_law
from maglevd.controllers.layout import COMMON_GAINS, COMMON_STATE
from maglevd.controllers.allocation import modal_component
from maglevd.controllers.rate_observer import BIAS_Z, load_mass_ratio
from maglevd.controllers.stages import (S_I_CMD, S_OBS, S_REF, S_RUN_S, S_U, S_VEL, begin, finish_modal,
                                        load_feedforward)

GAINS = COMMON_GAINS.extend([("law", N_LAW), ("gamma", N_EST), ("initial", N_EST), ("estimated_pose", 1),
                             ("mass_from_load", 1), ("load_gain", 2)])
# the 27 estimates (adaptive_law.EST_*) stay contiguous, named by group for the log
# (vertical: the D_A and D_B diagonals, then v_hat3..5; one message carries at most 15 fields)
STATE = COMMON_STATE.extend([("lateral", 6), ("vertical", 9), ("d_c", 12), ("s", 5)])
G_LAW, G_GAMMA, G_INITIAL = GAINS.offset("law"), GAINS.offset("gamma"), GAINS.offset("initial")
G_EST_POSE = GAINS.offset("estimated_pose")      # 1: the law sees the observer's pose (rate_observer)
G_MASS_FROM_LOAD = GAINS.offset("mass_from_load")  # 1: X's b_hat on the mass the Z load bias implies; 0 = off
S_BIAS_Z = S_OBS + BIAS_Z                         # the observer's acceleration bias on Z
# v_hat3 (Z's load) adapts at gamma.v3 x (1 + (start - 1) exp(-age / tau)): faster just after
# the controller starts, while it learns the payload, at gamma.v3 once at rest
G_LOAD_GAIN = GAINS.offset("load_gain")           # start multiple, tau (s)
# this law's psi soft start where controller.reference_rate.psi is null: faster than the
# others' 0.15 rad/s, which with its psi disturbance estimate at gamma v5 60 (was 120)
# takes psi's overshoot from the Table II offsets from 0.033 to 0.019 mrad (true pose) and
# its settling from 0.045 to 0.043 s; at 0.15 rad/s and v5 60 psi settled too late in 7 %
# of the Monte Carlo (docs/controllers.md, Headroom)
# and Z at 0.016 m/s, not the others' 0.0225: a loaded carrier on weak magnets then meets
# IA's limit later at the ramp's end (the +-20 % Monte Carlo over four seeds 993 / 1000
# against 989, with load_gain_start; the empty Z settles in 0.042 s instead of 0.032)
REFERENCE_RATE = {"Z": 0.016, "psi": 0.18}
S_EST, S_S = STATE.offset("lateral"), STATE.offset("s")
G_DT = COMMON_GAINS.offset("dt")


@kernel_jit
def _excess(state, d):
    """The last sample's command on DOF d minus what the allocated coil currents
    deliver (allocation.modal_component; 0 unless a coil was at its limit), for the
    law's hold_when_saturated."""
    e = state[S_U + d] - modal_component(state[S_I_CMD:S_I_CMD + 5], d)
    return e if abs(e) > 1e-6 * (1.0 + abs(state[S_U + d])) else 0.0


@kernel_jit
def mass_ratio(gains, state):
    """The carrier's mass over the nominal one (rate_observer.load_mass_ratio, from
    the static load the observer's Z bias has learnt within some 20 ms; the
    lateral law's own b_hat, adapting on the X error, learns it far slower).  1
    when off or without the observer (d stays 0)."""
    return load_mass_ratio(state[S_OBS:S_OBS + 15]) if gains[G_MASS_FROM_LOAD] != 0.0 else 1.0


@kernel_jit
def load_gain_scale(gains, state):
    """gamma.v3's multiple this sample: controller.adaptive.load_gain_start relaxing
    to 1 with load_gain_tau_s over the time the controller has run (stages' run_s;
    exactly 1 when the start is 1)."""
    return 1.0 + (gains[G_LOAD_GAIN] - 1.0) * math.exp(-state[S_RUN_S] / gains[G_LOAD_GAIN + 1])


@kernel_jit
def step(t, pose, coil_currents, gains, state, amp_volts):
    excess = (_excess(state, 0), _excess(state, 1), _excess(state, 2), _excess(state, 3), _excess(state, 4))
    begin(t, pose, coil_currents, gains, state)
    if gains[G_EST_POSE] == 1.0:
        pose = state[S_OBS:S_OBS + 15:3]           # the observer's pose: y of (y, y', d) per DOF
    adaptive_law(pose, state[S_VEL:S_VEL + 5], state[S_REF:S_REF + 5], gains[G_LAW:G_LAW + N_LAW],
                 gains[G_GAMMA:G_GAMMA + N_EST], gains[G_INITIAL:G_INITIAL + N_EST],
                 state[S_EST:S_EST + N_EST], gains[G_DT], state[S_S:S_S + 5], state[S_U:S_U + 5], excess,
                 mass_ratio(gains, state), load_gain_scale(gains, state))
    load_feedforward(gains, state)
    finish_modal(coil_currents, gains, state, amp_volts)


@kernel_jit
def continue_command(old_state, coil_currents, gains, state, amp_volts):
    """Bumpless switch: continue the old modal command through v_hat (u = ... - v_hat)."""
    for d in range(5):
        du = old_state[S_U + d] - state[S_U + d]
        k = EST_LATERAL + 3 * d + 2 if d < 2 else EST_V + d - 2
        state[S_EST + k] -= du
        state[S_U + d] += du
    finish_modal(coil_currents, gains, state, amp_volts)


def lam1(gp, gd):
    """Lam1: the slower root of s^2 + gd s + gp (eq. 3.15).  The paper asks for
    real roots; when they are complex (as with its own G_P, G_D) the real part
    gd / 2 is used and `real_roots` is False."""
    disc = gd * gd - 4.0 * gp
    if disc >= 0.0:
        return 0.5 * (gd - math.sqrt(disc)), True
    return 0.5 * gd, False


def fill_gains(config, gains):
    a = config["controller"]["adaptive"]
    law = gains[GAINS.slice("law")]
    law[0:2] = (a["lambda_x"], a["lambda_theta"])
    law[2:5] = a["gp"]
    law[5:8] = a["gd"]
    law[8:11] = [lam1(gp, gd)[0] for gp, gd in zip(a["gp"], a["gd"])]
    law[11] = a["projection"]
    law[12] = a["sigma"]
    law[13:18] = a["dead_zone"]
    law[18] = 1.0 if a["hold_when_saturated"] else 0.0
    c = config["controller"]
    gains[G_EST_POSE] = 1.0 if c["rates"] == "observer" and a["estimated_pose"] else 0.0
    gains[G_MASS_FROM_LOAD] = 1.0 if a["mass_from_load"] and c["rates"] == "observer" else 0.0
    gains[G_LOAD_GAIN:G_LOAD_GAIN + 2] = (a["load_gain_start"], a["load_gain_tau_s"])
    gamma = gains[GAINS.slice("gamma")]
    initial = gains[GAINS.slice("initial")]
    for k, name in enumerate(ESTIMATE_NAMES):
        gamma[k] = a["gamma"][name]
        initial[k] = a["initial"][name]


def init_state(gains, state):
    state[S_EST:S_EST + N_EST] = gains[GAINS.slice("initial")]
