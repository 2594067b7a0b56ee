# The fast adaptive design (issue 13): >= 100 Hz closed-loop on every DOF within the
# at-rest noise budget.  Paper 000's law with lambda 900 1/s laterally; G_P, G_D give
# each vertical loop the fast PID's proportional and derivative gains through the
# nominal D_B (zeta 0.72; with zeta 1 and G_P 1e6 IA's current noise was 66 mA, over
# the 54 mA, 2 %, of its limit); the observer at 100 Hz, and the law working on the
# observer's pose instead of the measured one (controller.adaptive.estimated_pose):
# with the measured pose IA sat at the clamp (3.9 V rms).  The Z load estimate
# adapts 10x slower than the default's (gamma v3 3e4): at 3e5 this fast Z loop took
# 0.11 s to settle 250 g from the Table II offsets and dropped 0.4 kg (sensor_range).
# X and theta have a soft start too (30 mm/s, 0.5 rad/s, with the deceleration): a step
# from the Table II offsets overshot 0.11 mm and 1.1 mrad (paper 000: 0.10, 0.33).  At
# 80 mm/s X overshot 0.001 mm empty but 0.034 mm with 250 g; at 30 mm/s 0.001 and
# 0.004 mm, X settling in 0.025 s instead of 0.012 s (scripts/reproduce_papers.py).  The
# default adaptive design keeps its step: there the X ramp cost Monte Carlo yield (its
# X disturbance estimate lags a ramp; docs/controllers.md, Headroom).  An excitation is
# never ramped, so the measured bandwidth is the same.  scripts/reproduce_papers.py
# prints all of it.
#   maglevd sim --config configs/adaptive_fast.yaml --duration 1 --out fast.mcap
loop:
  rate_hz: 20000
controller:
  type: adaptive
  reference_rate: {X: 0.04, theta: 0.5, Z: 0.018, psi: 0.15}   # psi: at the default law's 0.18 rad/s, 250 g overshot 0.27 mrad
  # Z at 18 mm/s, not the default 22.5: the Monte Carlo's misses were Z and psi settling in
  # 0.051-0.081 s with 0.20-0.25 kg on magnets 4-20 % weak, the loaded carrier braked too late
  # at the end of a faster ramp.  configs/campaigns/robustness_adaptive_fast.yaml: 250/250 and
  # 249/250 on seeds 2026 and 7 (246, 246 at 22.5), Z settling 0.042 s empty instead of 0.034
  # (docs/controllers.md, Monte Carlo)
  # X's, theta's and Z's ramps accelerate from rest over their first 30 % (a trapezoid; X
  # at 40 mm/s for about the same time): with 250 g from the Table II offsets X overshoots
  # 0.34 um against 0.37 empty (0.57 against 0.37 starting at full speed) and Z 0.97
  # against 0.72 um (0.59 against 0.23); over five noise seeds X 0.8-0.9x empty (0.9-2.2x
  # at full speed) and Z 1.2-1.8x (3.6-56x).  The +-20 % Monte Carlo, Z then at 22.5 mm/s: 245/250 (238/250;
  # 243/250 with phi and psi accelerating too, which costs them 9 ms of settling).  Z
  # settles 7 ms later (0.034 s).  The default designs start at full speed (docs/controllers.md, Headroom)
  reference_acceleration: {X: 0.3, theta: 0.3, Z: 0.3, phi: 0.0, psi: 0.0}
  rates: observer
  observer:
    bandwidth_hz: [100, 100, 100, 100, 100]
    # the payload unknown at the release: Z's bias takes up about half of it within 1 ms (docs/controllers.md, The observer's start)
    # (with 250 g the X overshoot from the Table II offsets: PID 1.6 -> 1.0 um, adaptive 1.1 -> 0.6)
    initial_load_std: 5.0
  adaptive:
    lambda_x: 900.0
    lambda_theta: 900.0
    gp: [440000.0, 450000.0, 450000.0]
    gd: [961.0, 961.0, 961.0]
    estimated_pose: true
    load_gain_start: 1.0      # its Z load estimate at gamma v3 from the start (the default law's 3x start is not this design's)
    gamma:
      v3: 30000.0
