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
from maglevd.controllers.reference import EXC_DOF, M_GOAL
from maglevd.controllers.stages import (G_OBS_MASS, S_I_CMD, S_OBS, S_REF, S_REF_MOVE, S_U, S_VEL, begin,
                                        estimated_pose, finish_modal, load_feedforward, mass_scale)

GAINS = COMMON_GAINS.extend([("kp", 5), ("ki", 5), ("kd", 5), ("z_max", 5), ("bang_threshold", 5),
                             ("bang_level", 5), ("estimated_pose", 1), ("integration_band", 5),
                             ("hold_while_moving", 5)])
STATE = COMMON_STATE.extend([("integrator", 5)])
G_KP, G_KI, G_KD, G_ZMAX = GAINS.offset("kp"), GAINS.offset("ki"), GAINS.offset("kd"), GAINS.offset("z_max")
G_BANG_T, G_BANG_L = GAINS.offset("bang_threshold"), GAINS.offset("bang_level")
G_EST_POSE = GAINS.offset("estimated_pose")      # 1: the error from the observer's pose (rate_observer)
G_INT_BAND = GAINS.offset("integration_band")    # integral separation (pid_law): 0 = always integrate
G_HOLD = GAINS.offset("hold_while_moving")       # per DOF, 1: no integration while its reference moves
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
# Z ramps at 0.021 m/s, not the others' 0.0225: over four Monte Carlo seeds (1000 runs) 992
# meet every limit against 983, the misses loaded carriers on weak magnets braked too late
# at the ramp's end; the light payloads' slowest Z settling 0.047 s against 0.045 (at
# 0.019-0.020 m/s 994-995 runs, but the light ones within 0.5-1.5 ms of the 0.05 s limit)
REFERENCE_RATE = {"X": 0.03, "Z": 0.021, "psi": 0.12}


@kernel_jit
def _error(pose, state, d, estimated):
    """e = ref - y on DOF d, y the measured pose or the observer's estimate."""
    return state[S_REF + d] - (state[S_OBS + 3 * d] if estimated else pose[d])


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
        state[S_U + d] = pid_update(_error(pose, state, d, estimated), -state[S_VEL + d], gains[G_KP + d],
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
    gains[G_EST_POSE] = estimated_pose(config)
    bang = config["controller"]["pid"]["bang_bang"]
    if bang["enabled"]:
        gains[GAINS.slice("bang_threshold")] = bang["threshold"]
        gains[GAINS.slice("bang_level")] = bang["level"]
