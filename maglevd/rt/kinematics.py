"""Pose of the carrier from the five gap sensors (inverse of paper 001 eq. 13).

    h1 = X - bs theta          h2 = Z - as phi          h3 = X + bs theta
    h4 = Z + as phi + bs psi   h5 = Z + as phi - bs psi
(paper 001 writes zeta for the pitch angle psi).  ``geometry`` is
float64[2] = (as, bs) in metres.
"""
import numpy as np
from hal.kernel_jit import kernel_jit


def geometry(kin_config):
    return np.array([kin_config["sensor_as"], kin_config["sensor_bs"]])


@kernel_jit
def pose_from_gaps(h, geometry, pose):
    """pose = (X, theta, Z, phi, psi) from sensor displacements h[0:5] (m)."""
    a_s, b_s = geometry[0], geometry[1]
    rear = 0.5 * (h[3] + h[4])                 # = Z + as phi
    pose[0] = 0.5 * (h[0] + h[2])
    pose[1] = (h[2] - h[0]) / (2.0 * b_s)
    pose[2] = 0.5 * (h[1] + rear)
    pose[3] = (rear - h[1]) / (2.0 * a_s)
    pose[4] = (h[3] - h[4]) / (2.0 * b_s)


@kernel_jit
def gaps_from_pose(pose, geometry, h):
    """Paper 001 eq. 13: sensor displacements h[0:5] for a pose."""
    a_s, b_s = geometry[0], geometry[1]
    X, theta, Z, phi, psi = pose[0], pose[1], pose[2], pose[3], pose[4]
    h[0] = X - b_s * theta
    h[1] = Z - a_s * phi
    h[2] = X + b_s * theta
    h[3] = Z + a_s * phi + b_s * psi
    h[4] = Z + a_s * phi - b_s * psi


# ---- input transforms, paper 000 eq. 3.1-3.2 ---------------------------------
# Modal inputs u = (u1 .. u5) drive X, theta, Z, phi, psi; the coil currents
# are (I1, I2, IA, IC, ID) with IA = IB.  u3, u4, u5 are eq. 3.2 as printed.
# For u1, u2 the stage's axes fix the signs: I1 drives the front magnets A, B
# (y = +a) and I2 the rear ones, both towards +X, so +X needs I1 + I2 and a
# positive yaw needs the rear pushed harder: u2 = I2 - I1 (eq. 3.1 up to the
# sign convention of theta, which the paper leaves open).

@kernel_jit
def modal_from_currents(currents, u):
    """u = T I (eq. 3.1-3.2)."""
    i1, i2, ia, ic, i_d = currents[0], currents[1], currents[2], currents[3], currents[4]
    u[0] = i1 + i2
    u[1] = i2 - i1
    u[2] = 2.0 * ia + ic + i_d
    u[3] = ic - i_d
    u[4] = 2.0 * ia - ic - i_d


@kernel_jit
def currents_from_modal(u, currents):
    """I = T^-1 u, the inverse of eq. 3.1-3.2."""
    currents[0] = 0.5 * (u[0] - u[1])
    currents[1] = 0.5 * (u[0] + u[1])
    currents[2] = 0.25 * (u[2] + u[4])
    rear = 0.25 * (u[2] - u[4])            # (IC + ID) / 2
    currents[3] = rear + 0.5 * u[3]
    currents[4] = rear - 0.5 * u[3]
