# The kinematic PID designed by a discrete LQR instead of pole placement, at the default design's
# -3 dB bandwidth (66 Hz on the linear model): python scripts/design_gains.py --lqr 66.
# The cost is Q = diag(w_i^2, 1, 0) on [int y, y, y'] and R = rho on the modal command; rho is the
# noise-versus-bandwidth trade (maglevd/design/lqr_pid.py).  Compare it with the default (pole
# placement, 60 Hz poles) in scripts/reproduce_papers.py and design_gains.py --analyse.
loop:
  rate_hz: 20000
controller:
  type: pid
  partition: kinematic
  pid:
    kinematic:
      kp: [5743.6, 898.48, 2.2372e+05, 10667.0, 22709.0]
      ki: [4.45e+05, 70073.0, 1.7705e+07, 8.4486e+05, 1.7891e+06]
      kd: [22.099, 3.4612, 864.19, 41.212, 87.647]
