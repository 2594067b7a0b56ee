"""`controller.type: pid`, `partition: kinematic` — paper 001's second partition.

Five SISO PID loops on the modal coordinates X, theta, Z, phi, psi (the pose
from the kinematics, paper 001 eq. 13), each commanding its modal input
u1..u5 (paper 000 eq. 3.1-3.2), which the kinematics decouple.
"""
from hal.kernel_jit import kernel_jit
from maglevd.controllers.allocation import modal_component
from maglevd.controllers.layout import COMMON_GAINS, COMMON_STATE
from maglevd.controllers.pid_law import integrates, pid_update
from maglevd.controllers.rate_observer import load_mass_ratio
from maglevd.controllers.reference import EXC_DOF, M_GOAL, N_MOVE, move_rate
from maglevd.controllers.stages import (G_OBS_MASS, G_REF_ACCEL, G_REF_DECEL, G_REF_RATE, G_REF_SYNC, S_I_CMD,
                                        S_OBS, S_REF, S_REF_MOVE, S_U, S_VEL, begin, estimated_pose, finish_modal,
                                        load_feedforward, mass_scale)

GAINS = COMMON_GAINS.extend([("kp", 5), ("ki", 5), ("kd", 5), ("z_max", 5), ("bang_threshold", 5),
                             ("bang_level", 5), ("estimated_pose", 1), ("integration_band", 5),
                             ("hold_while_moving", 5), ("rate_feedforward", 5)])
STATE = COMMON_STATE.extend([("integrator", 5)])
G_KP, G_KI, G_KD, G_ZMAX = GAINS.offset("kp"), GAINS.offset("ki"), GAINS.offset("kd"), GAINS.offset("z_max")
G_BANG_T, G_BANG_L = GAINS.offset("bang_threshold"), GAINS.offset("bang_level")
G_EST_POSE = GAINS.offset("estimated_pose")      # 1: the error from the observer's pose (rate_observer)
G_INT_BAND = GAINS.offset("integration_band")    # integral separation (pid_law): 0 = always integrate
G_HOLD = GAINS.offset("hold_while_moving")       # per DOF, 1: no integration while its reference moves
G_RATE_FF = GAINS.offset("rate_feedforward")    # per DOF: kd on this * the reference's rate - the rate
S_INTEGRATOR = STATE.offset("integrator")
G_DT, G_EXC = COMMON_GAINS.offset("dt"), COMMON_GAINS.offset("exc")
# this design's soft start where controller.reference_rate.X / .psi is null (registry.reference_rates):
# X ramps in and its integrator holds meanwhile (hold_while_moving), so the lateral coils
# never saturate and a heavier carrier lags the ramp no more than an empty one (from the
# Table II offsets X settles in 0.032 s at 0 kg and 0.027-0.031 s up to 0.40 kg, where a
# step settled in 0.010 s empty and 0.029-0.035 s from 0.25 kg; docs/controllers.md, Headroom).
# psi ramps at 0.12 rad/s, not the others' 0.15: IA, which also lifts, then has current
# left to brake a loaded carrier (0.35 kg: psi 0.066 s against 0.068 at 0.15; 0.40 kg: Z and
# psi 0.094 s against 0.109 and 0.095; Monte Carlo PID 249/250 and 247/250 on the two seeds,
# 247 and 246 at 0.15), for 0.007 s more empty (0.039 s).
# Z's D term takes the ramp's rate (rate_feedforward), so the carrier follows the ramp
# instead of lagging it and catching up past its end; the ramp then sets Z's settling.  It
# runs at 0.017 m/s and starts from rest over its first 20 % (its table row's
# reference_acceleration: a full-speed start kicks IA down at the release, as the lag did not).  From the Table II
# offsets Z settles in 0.039 s empty (0.045 s lagging a 0.021 m/s ramp); the +-20 % Monte
# Carlo over five seeds of 1000 runs meets every limit in 995-999 (982-990 lagging), the
# slowest Z 0.041 s in 99 runs of 100 (0.049-0.054).  At 0.40 kg, where IA is at its limit
# from the start, Z settles in 0.102 s against 0.094 (docs/controllers.md, Monte Carlo)
REFERENCE_RATE = {"X": 0.03, "Z": 0.017, "psi": 0.12}


@kernel_jit
def _error(pose, state, d, estimated):
    """e = ref - y on DOF d, y the measured pose or the observer's estimate."""
    return state[S_REF + d] - (state[S_OBS + 3 * d] if estimated else pose[d])


@kernel_jit
def _fed_rate(gains, state, d):
    """The share (rate_feedforward) of DOF d's reference rate along its move that the
    D term takes, kd (this - rate): 0 off a move and under an excitation."""
    if gains[G_RATE_FF + d] == 0.0 or gains[G_EXC + EXC_DOF] >= 0.0:
        return 0.0
    return gains[G_RATE_FF + d] * move_rate(state[S_REF_MOVE:S_REF_MOVE + N_MOVE], gains[G_REF_RATE:G_REF_RATE + 5],
                                            gains[G_REF_SYNC] != 0.0, gains[G_REF_ACCEL:G_REF_ACCEL + 5],
                                            gains[G_REF_DECEL], d)


@kernel_jit
def step(t, pose, coil_currents, gains, state, amp_volts):
    begin(t, pose, coil_currents, gains, state)
    dt = gains[G_DT]
    estimated = gains[G_EST_POSE] == 1.0
    for d in range(5):
        # while the reference is on its way the error is the loop's lag behind a ramp: integrated,
        # it overshoots at the end (the static load is the observer's feedforward meanwhile)
        # (an excitation is not a move: its loop is the one being measured)
        moving = gains[G_HOLD + d] != 0.0 and gains[G_EXC + EXC_DOF] < 0.0 and \
            state[S_REF + d] != state[S_REF_MOVE + M_GOAL + d]
        ki = 0.0 if moving else gains[G_KI + d]
        state[S_U + d] = pid_update(_error(pose, state, d, estimated),
                                    _fed_rate(gains, state, d) - state[S_VEL + d], gains[G_KP + d],
                                    ki, gains[G_KD + d], gains[G_ZMAX + d], dt, state,
                                    S_INTEGRATOR + d, gains[G_INT_BAND + d], gains[G_BANG_T + d],
                                    gains[G_BANG_L + d])
    load_feedforward(gains, state)
    mass_scale(gains, state)
    finish_modal(coil_currents, gains, state, amp_volts)
    # anti-windup through the allocation: where the coils could not deliver the
    # command, this sample's integration is undone if it pushed further that way
    for d in range(5):
        e = _error(pose, state, d, estimated)
        excess = state[S_U + d] - modal_component(state[S_I_CMD:S_I_CMD + 5], d)
        if abs(excess) > 1e-9 and excess * e > 0.0 and integrates(e, gains[G_INT_BAND + d], gains[G_BANG_T + d]):
            state[S_INTEGRATOR + d] -= gains[G_KI + d] * e * dt


@kernel_jit
def continue_command(old_state, coil_currents, gains, state, amp_volts):
    """Bumpless switch: continue the old modal command through the integrators (on
    a DOF whose command mass_scale multiplies by the mass ratio, the integrator
    takes du / ratio, so the next sample's scaled command continues it too)."""
    ratio = load_mass_ratio(state[S_OBS:S_OBS + 15])
    for d in range(5):
        du = old_state[S_U + d] - state[S_U + d]
        state[S_INTEGRATOR + d] += du / ratio if gains[G_OBS_MASS + d] != 0.0 else du
        state[S_U + d] += du
    finish_modal(coil_currents, gains, state, amp_volts)


def fill_gains(config, gains):
    pid = config["controller"]["pid"]["kinematic"]
    for name in ("kp", "ki", "kd", "z_max"):
        gains[GAINS.slice(name)] = pid[name]
    gains[GAINS.slice("integration_band")] = pid["integration_band"]
    gains[GAINS.slice("hold_while_moving")] = pid["hold_while_moving"]
    gains[GAINS.slice("rate_feedforward")] = pid["rate_feedforward"]
    gains[G_EST_POSE] = estimated_pose(config)
    bang = config["controller"]["pid"]["bang_bang"]
    if bang["enabled"]:
        gains[GAINS.slice("bang_threshold")] = bang["threshold"]
        gains[GAINS.slice("bang_level")] = bang["level"]
