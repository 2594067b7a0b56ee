"""The stages every current-commanding controller shares, around its own law:

    begin:   reference (maglevd.controllers.reference) and pose rates (velocity_filter)
    finish:  modal command u -> coil currents (eq. 3.1-3.2 inverse) -> limits ->
             current loops (current_loop) -> amplifier volts
"""
from numba import njit

from maglevd.controllers.current_loop import current_loops
from maglevd.controllers.layout import COMMON_GAINS as G
from maglevd.controllers.layout import COMMON_STATE as S
from maglevd.controllers.reference import reference
from maglevd.controllers.velocity_filter import velocity_step
from maglevd.rt.kinematics import currents_from_modal

G_DT, G_VEL_W, G_VEL_ZETA = G.offset("dt"), G.offset("vel_w"), G.offset("vel_zeta")
G_CUR_KP, G_CUR_KI, G_CUR_FF = G.offset("cur_kp"), G.offset("cur_ki"), G.offset("cur_ff")
G_V_CLAMP, G_I_MAX, G_REF, G_EXC = G.offset("v_clamp"), G.offset("i_max"), G.offset("ref"), G.offset("exc")
G_REF_RATE = G.offset("ref_rate")
S_POSE_F, S_VEL, S_REF, S_U = S.offset("pose_f"), S.offset("vel"), S.offset("ref"), S.offset("u")
S_I_CMD, S_CUR_INT, S_STARTED = S.offset("i_cmd"), S.offset("cur_int"), S.offset("started")


@njit(cache=True, nogil=True)
def begin(t, pose, gains, state):
    """Reference and pose-rate estimate for this sample, into the state."""
    reference(t, gains[G_REF:G_REF + 5], gains[G_EXC:G_EXC + 7], state[S_REF:S_REF + 5],
              gains[G_REF_RATE:G_REF_RATE + 5], gains[G_DT], state[S_STARTED] != 0.0)
    velocity_step(pose, gains[G_VEL_W], gains[G_VEL_ZETA], gains[G_DT], state, S_POSE_F, S_VEL,
                  state[S_STARTED] != 0.0)
    state[S_STARTED] = 1.0


@njit(cache=True, nogil=True)
def finish_currents(coil_currents, gains, state, amp_volts):
    """Limit the coil current commands in the state and run the current loops."""
    i_cmd = state[S_I_CMD:S_I_CMD + 5]
    for k in range(5):
        lim = gains[G_I_MAX + k]
        if i_cmd[k] > lim:
            i_cmd[k] = lim
        elif i_cmd[k] < -lim:
            i_cmd[k] = -lim
    current_loops(i_cmd, coil_currents, gains[G_CUR_KP:G_CUR_KP + 5], gains[G_CUR_KI:G_CUR_KI + 5],
                  gains[G_CUR_FF:G_CUR_FF + 5], gains[G_V_CLAMP], gains[G_DT], state, S_CUR_INT, amp_volts)


@njit(cache=True, nogil=True)
def finish_modal(coil_currents, gains, state, amp_volts):
    """From the modal command u in the state to amplifier volts."""
    currents_from_modal(state[S_U:S_U + 5], state[S_I_CMD:S_I_CMD + 5])
    finish_currents(coil_currents, gains, state, amp_volts)
