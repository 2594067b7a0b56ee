"""The stages every current-commanding controller shares, around its own law:

    begin:   reference (maglevd.controllers.reference) and pose rates (velocity_filter,
             or rate_observer on the pose and the measured coil currents)
    load_feedforward, mass_scale:   the static load and the carrier's mass the
             observer has learnt, applied to a law's modal command
    finish:  modal command u -> coil currents (eq. 3.1-3.2 inverse) within the
             coils' limits (allocation) ->
             current loops (current_loop) -> amplifier volts
"""
from hal.kernel_jit import kernel_jit
from maglevd.controllers.allocation import allocate
from maglevd.controllers.current_loop import current_loops
from maglevd.controllers.layout import COMMON_GAINS as G
from maglevd.controllers.layout import COMMON_STATE as S
from maglevd.controllers.rate_observer import N_COV, load_mass_ratio, observer_step
from maglevd.controllers.reference import N_MOVE, reference
from maglevd.controllers.velocity_filter import velocity_step
from maglevd.rt.kinematics import currents_from_modal

G_DT, G_VEL_W, G_VEL_ZETA = G.offset("dt"), G.offset("vel_w"), G.offset("vel_zeta")
G_CUR_KP, G_CUR_KI, G_CUR_FF = G.offset("cur_kp"), G.offset("cur_ki"), G.offset("cur_ff")
G_V_CLAMP, G_I_MAX, G_REF, G_EXC = G.offset("v_clamp"), G.offset("i_max"), G.offset("ref"), G.offset("exc")
G_REF_RATE, G_REF_SYNC = G.offset("ref_rate"), G.offset("ref_sync")
G_REF_ACCEL, G_REF_DECEL = G.offset("ref_accel"), G.offset("ref_decel")
G_RATES = G.offset("rates")
G_OBS_AD, G_OBS_BD, G_OBS_L = G.offset("obs_ad"), G.offset("obs_bd"), G.offset("obs_l")
G_ALLOC_W, G_OBS_FF, G_OBS_MASS = G.offset("alloc_w"), G.offset("obs_ff"), G.offset("obs_mass")
G_OBS_NOISE_Z, G_OBS_P0_Z = G.offset("obs_noise_z"), G.offset("obs_p0_z")
S_POSE_F, S_VEL, S_REF, S_U = S.offset("pose_f"), S.offset("vel"), S.offset("ref"), S.offset("u")
S_I_CMD, S_CUR_INT, S_RUN_S = S.offset("i_cmd"), S.offset("cur_int"), S.offset("run_s")
S_OBS, S_OBS_COV_Z, S_REF_MOVE = S.offset("obs"), S.offset("obs_cov_z"), S.offset("ref_move")


@kernel_jit
def begin(t, pose, coil_currents, gains, state):
    """Reference and pose-rate estimate for this sample, into the state: from the
    velocity filter, or from the observer on pose and measured currents."""
    started = state[S_RUN_S] != 0.0
    reference(t, gains[G_REF:G_REF + 5], gains[G_EXC:G_EXC + 7], state[S_REF:S_REF + 5],
              gains[G_REF_RATE:G_REF_RATE + 5], gains[G_REF_SYNC] != 0.0, gains[G_REF_ACCEL:G_REF_ACCEL + 5],
              gains[G_REF_DECEL], gains[G_DT], started, pose, state[S_REF_MOVE:S_REF_MOVE + N_MOVE])
    if gains[G_RATES] == 1.0:
        observer_step(pose, coil_currents, gains[G_OBS_AD:G_OBS_AD + 45], gains[G_OBS_BD:G_OBS_BD + 15],
                      gains[G_OBS_L:G_OBS_L + 15], gains[G_OBS_MASS:G_OBS_MASS + 5], state[S_OBS:S_OBS + 15],
                      state[S_VEL:S_VEL + 5], started, gains[G_OBS_NOISE_Z:G_OBS_NOISE_Z + 3],
                      gains[G_OBS_P0_Z:G_OBS_P0_Z + N_COV], state[S_OBS_COV_Z:S_OBS_COV_Z + N_COV])
    else:
        velocity_step(pose, gains[G_VEL_W], gains[G_VEL_ZETA], gains[G_DT], state, S_POSE_F, S_VEL, started)
    state[S_RUN_S] += gains[G_DT]


def estimated_pose(config):
    """1.0 where a PID's errors come from the observer's pose (controller.observer.pose:
    estimated, with the observer running), else 0.0: its gains' estimated_pose flag."""
    c = config["controller"]
    return 1.0 if c["rates"] == "observer" and c["observer"]["pose"] == "estimated" else 0.0


@kernel_jit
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


@kernel_jit
def load_feedforward(gains, state):
    """Add -d_hat / b to the modal command: the static load (a payload, an offset
    force) the observer's acceleration bias has learnt, cancelled directly rather
    than waiting for an integrator or an adaptive estimate to wind up."""
    for d in range(5):
        state[S_U + d] -= gains[G_OBS_FF + d] * state[S_OBS + 3 * d + 2]


@kernel_jit
def mass_scale(gains, state):
    """Scale the modal command of each DOF the observer models on the carrier's
    mass (obs_mass) by that mass over the nominal one (rate_observer.load_mass_ratio):
    the loop then sees the nominal plant, whatever the payload."""
    ratio = load_mass_ratio(state[S_OBS:S_OBS + 15])
    for d in range(5):
        if gains[G_OBS_MASS + d] != 0.0:
            state[S_U + d] *= ratio


@kernel_jit
def finish_modal(coil_currents, gains, state, amp_volts):
    """From the modal command u in the state to amplifier volts: the currents
    allocated within the coils' limits (allocation), or each coil clipped alone."""
    currents_from_modal(state[S_U:S_U + 5], state[S_I_CMD:S_I_CMD + 5])
    if gains[G_ALLOC_W + 2] > 0.0:
        allocate(state[S_U:S_U + 5], gains[G_I_MAX:G_I_MAX + 5], gains[G_ALLOC_W:G_ALLOC_W + 5],
                 state[S_I_CMD:S_I_CMD + 5])
    finish_currents(coil_currents, gains, state, amp_volts)
