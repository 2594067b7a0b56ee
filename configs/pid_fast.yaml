# The fast kinematic PID: >= 100 Hz closed-loop bandwidth on every DOF within the at-rest noise budget.
# Gains: python scripts/design_gains.py --f-pid 90 --zeta 0.7 (pole placement on the linearised stage);
# the error and the rates both from the observer (controller.observer.pose: estimated) at 100 Hz, which is
# what keeps the noise down: see README, "Quiet at rest".  X and theta have a soft start
# (30 mm/s, 0.5 rad/s): a step from the Table II offsets overshot 0.11 mm and 0.76 mrad
# (paper 000: 0.10, 0.33).  At 80 mm/s X overshot 0.002 mm empty but 0.054 mm with 250 g
# (the lateral coils at their limit, a heavier carrier); at 30 mm/s, the kinematic PID's
# own X rate, 0.001 and 0.007 mm, X settling in 0.025 s instead of 0.011 s.  psi ramps at
# 0.12 rad/s (the others' 0.15): with 250 g psi overshot 0.041 mrad against 0.014 empty and
# Z 0.019 against 0.010 mm; at 0.12 (scripts/reproduce_papers.py today) 0.017 and 0.008 (empty 0.019, 0.008),
# psi settling 0.037 s.
loop:
  rate_hz: 20000
controller:
  type: pid
  reference_rate: {X: 0.03, theta: 0.5, Z: 0.018, psi: 0.12}
  # Z at 18 mm/s, not the default 22.5: the Monte Carlo's misses were Z and psi settling in
  # 0.051-0.079 s with 0.22-0.25 kg on magnets 4-20 % weak.  configs/campaigns/
  # robustness_pid_fast.yaml: 250/250 and 249/250 on seeds 2026 and 7 (248, 246 at 22.5), Z
  # settling 0.040 s empty instead of 0.038 (docs/controllers.md, Monte Carlo)
  # X's and Z's ramps accelerate from rest over their first 30 % (a trapezoid): with 250 g
  # from the Table II offsets, over five noise seeds, every DOF's overshoot within 1.1x
  # empty (X 0.5-1.5x, Z 0.8-1.7x, psi 0.9-2.4x at full speed); the +-20 % Monte
  # Carlo, Z then at 22.5 mm/s, 245/250 (239/250); X and Z settle 7 ms later (0.032, 0.038 s).  theta keeps its
  # full-speed start: accelerating it too overshot 0.24 mrad against 0.17
  reference_acceleration: {X: 0.3, Z: 0.3}
  partition: kinematic
  rates: observer
  observer:
    pose: estimated
    bandwidth_hz: [100, 100, 100, 100, 100]
    # the payload unknown at the release: Z's bias takes up about half of it within 1 ms (docs/controllers.md, The observer's start)
    # (with 250 g the X overshoot from the Table II offsets: PID 1.6 -> 1.0 um, adaptive 1.1 -> 0.6)
    initial_load_std: 5.0
  pid:
    kinematic:
      kp: [19390, 3036, 7.5753e+05, 36124, 76845]
      ki: [2.311e+06, 3.6238e+05, 9.0716e+07, 4.3267e+06, 9.1931e+06]
      kd: [40.953, 6.4217, 1607.6, 76.673, 162.91]
      # Z's D term on the measured rate alone, as this design was validated: feeding the ramp's
      # rate forward (the default design's) changed its Monte Carlo by a run or none (995/1000
      # and 993 against 995 and 994 over 1000 runs, seeds 2026 and 7)
      rate_feedforward: [0, 0, 0, 0, 0]
