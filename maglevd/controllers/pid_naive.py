"""`controller.type: pid`, `partition: naive` — paper 001's first partition.

Each gap sensor with the coil nearest to it, five independent SISO PID loops
from sensor displacement to coil current: h1 -> I1, h3 -> I2 (the lateral
sensors at the front and rear stabilizers), h4 -> IA, h5 -> IC, h2 -> ID
(the vertical sensors at the levitators nearest them).  Tuned one by one they
are stable; together the coils' cross-coupling spoils them, as paper 001 found.
With `controller.observer.pose: estimated` (the default) each loop's error is
from the gaps of the observer's pose, as the kinematic PID's is from the pose:
the measured gaps' noise through kp had put IA at 0.92 V rms at rest.
"""
from hal.kernel_jit import kernel_jit
from maglevd.controllers.layout import COMMON_GAINS, COMMON_STATE
from maglevd.controllers.pid_law import pid_update
from maglevd.controllers.stages import S_I_CMD, S_OBS, S_REF, S_VEL, begin, estimated_pose, finish_currents
from maglevd.rt.kinematics import gaps_from_pose

# sensor j drives coil PAIRING[j]
PAIRING = (0, 4, 1, 2, 3)          # h1->I1, h2->ID, h3->I2, h4->IA, h5->IC

GAINS = COMMON_GAINS.extend([("kp", 5), ("ki", 5), ("kd", 5), ("z_max", 5), ("geometry", 2),
                             ("estimated_pose", 1)])
STATE = COMMON_STATE.extend([("integrator", 5), ("h", 5), ("h_ref", 5), ("h_dot", 5)])
G_KP, G_KI, G_KD, G_ZMAX = GAINS.offset("kp"), GAINS.offset("ki"), GAINS.offset("kd"), GAINS.offset("z_max")
G_GEOMETRY = GAINS.offset("geometry")
G_EST_POSE = GAINS.offset("estimated_pose")      # 1: the gaps of the observer's pose, not the measured ones
S_INTEGRATOR, S_H, S_H_REF, S_H_DOT = (STATE.offset(n) for n in ("integrator", "h", "h_ref", "h_dot"))
G_DT = COMMON_GAINS.offset("dt")


@kernel_jit
def step(t, pose, coil_currents, gains, state, amp_volts):
    begin(t, pose, coil_currents, gains, state)
    geo = gains[G_GEOMETRY:G_GEOMETRY + 2]
    h, h_ref, h_dot = state[S_H:S_H + 5], state[S_H_REF:S_H_REF + 5], state[S_H_DOT:S_H_DOT + 5]
    if gains[G_EST_POSE] == 1.0:
        pose = state[S_OBS:S_OBS + 15:3]             # the observer's pose: y of (y, y', d) per DOF
    gaps_from_pose(pose, geo, h)                     # back to what each sensor reads
    gaps_from_pose(state[S_REF:S_REF + 5], geo, h_ref)
    gaps_from_pose(state[S_VEL:S_VEL + 5], geo, h_dot)
    dt = gains[G_DT]
    for j in range(5):
        coil = PAIRING[j]
        state[S_I_CMD + coil] = pid_update(h_ref[j] - h[j], -h_dot[j], gains[G_KP + j], gains[G_KI + j],
                                           gains[G_KD + j], gains[G_ZMAX + j], dt, state, S_INTEGRATOR + j,
                                           0.0, 0.0, 0.0)
    finish_currents(coil_currents, gains, state, amp_volts)


@kernel_jit
def continue_command(old_state, coil_currents, gains, state, amp_volts):
    """Bumpless switch: continue the old coil current commands through the integrators."""
    for k in range(5):
        di = old_state[S_I_CMD + k] - state[S_I_CMD + k]
        for j in range(5):
            if PAIRING[j] == k:
                state[S_INTEGRATOR + j] += di
        state[S_I_CMD + k] += di
    finish_currents(coil_currents, gains, state, amp_volts)


def fill_gains(config, gains):
    pid = config["controller"]["pid"]["naive"]
    for name in ("kp", "ki", "kd", "z_max"):
        gains[GAINS.slice(name)] = pid[name]
    k = config["kinematics"]
    gains[GAINS.slice("geometry")] = (k["sensor_as"], k["sensor_bs"])
    gains[G_EST_POSE] = estimated_pose(config)
