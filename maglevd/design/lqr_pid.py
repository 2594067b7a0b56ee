"""PID gains from a discrete LQR on one modal DOF (python-control's dlqr).

A PID on a modal coordinate is state feedback on [int y, y, y'] (with the
reference at 0, e = -y):  u = -K [int y, y, y']  is  kp = K1, ki = K0, kd = K2.
So the linearised modal plant m y'' = k y + g u (the current loop taken as
ideal, as the pole-placement design does), augmented with the integral of y
and discretised at the loop period, gives the three gains from one quadratic
cost: Q = diag(w_i^2, 1, 0) on [int y, y, y'] and R = rho on u.  rho is the
noise-versus-bandwidth trade made explicit: a smaller rho buys bandwidth with
command (and so with sensor noise through the loop); lqr_for_bandwidth picks
the rho that puts the linear closed loop's -3 dB point at a target.
"""
import math

import control
import numpy as np


def augmented_plant(m, k, g, dt):
    """The discrete (A, B) of x = [int y, y, y'] for m y'' = k y + g u."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, k / m, 0.0]])
    b = np.array([[0.0], [0.0], [g / m]])
    d = control.c2d(control.ss(a, b, np.eye(3), np.zeros((3, 1))), dt)
    return d.A, d.B


def lqr_pid(m, k, g, dt, w_int, rho):
    """(kp, ki, kd) of the discrete LQR with Q = diag(w_int^2, 1, 0), R = rho."""
    ad, bd = augmented_plant(m, k, g, dt)
    gain, _, _ = control.dlqr(ad, bd, np.diag([w_int ** 2, 1.0, 0.0]), np.array([[rho]]))
    return float(gain[0, 1]), float(gain[0, 0]), float(gain[0, 2])


def closed_loop_bandwidth_hz(m, k, g, kp, ki, kd):
    """-3 dB frequency of y/r for the PID (derivative on the measurement) on the
    ideal modal plant, continuous time: y/r = (kp s + ki) g / (m s^3 + g kd s^2 + (g kp - k) s + g ki)."""
    t = control.tf([g * kp, g * ki], [m, g * kd, g * kp - k, g * ki])
    return float(control.bandwidth(t)) / (2 * math.pi)


def lqr_for_bandwidth(m, k, g, dt, f_hz, w_int_ratio=0.3):
    """The LQR PID whose linear closed loop has its -3 dB point at f_hz: rho by
    bisection (in log), w_int = w_int_ratio * 2 pi f_hz.  Returns (kp, ki, kd, rho)."""
    w_int = w_int_ratio * 2 * math.pi * f_hz
    lo, hi = -40.0, 10.0                 # log10 rho
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        kp, ki, kd = lqr_pid(m, k, g, dt, w_int, 10 ** mid)
        if closed_loop_bandwidth_hz(m, k, g, kp, ki, kd) > f_hz:
            lo = mid                     # too fast: more weight on the command
        else:
            hi = mid
    rho = 10 ** (0.5 * (lo + hi))
    return (*lqr_pid(m, k, g, dt, w_int, rho), rho)
