"""Pose of the carrier from the five gap sensors (inverse of paper 001 eq. 13).

    h1 = X - bs theta          h2 = Z - as phi          h3 = X + bs theta
    h4 = Z + as phi + bs psi   h5 = Z + as phi - bs psi
(paper 001 writes zeta for the pitch angle psi).  ``geometry`` is
float64[2] = (as, bs) in metres.
"""
import numpy as np
from numba import njit


def geometry(kin_config):
    return np.array([kin_config["sensor_as"], kin_config["sensor_bs"]])


@njit(cache=True, nogil=True)
def pose_from_gaps(h, geometry, pose):
    """pose = (X, theta, Z, phi, psi) from sensor displacements h[0:5] (m)."""
    a_s, b_s = geometry[0], geometry[1]
    rear = 0.5 * (h[3] + h[4])                 # = Z + as phi
    pose[0] = 0.5 * (h[0] + h[2])
    pose[1] = (h[2] - h[0]) / (2.0 * b_s)
    pose[2] = 0.5 * (h[1] + rear)
    pose[3] = (rear - h[1]) / (2.0 * a_s)
    pose[4] = (h[3] - h[4]) / (2.0 * b_s)


@njit(cache=True, nogil=True)
def gaps_from_pose(pose, geometry, h):
    """Paper 001 eq. 13: sensor displacements h[0:5] for a pose."""
    a_s, b_s = geometry[0], geometry[1]
    X, theta, Z, phi, psi = pose[0], pose[1], pose[2], pose[3], pose[4]
    h[0] = X - b_s * theta
    h[1] = Z - a_s * phi
    h[2] = X + b_s * theta
    h[3] = Z + a_s * phi + b_s * psi
    h[4] = Z + a_s * phi - b_s * psi
