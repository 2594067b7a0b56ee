# The fast adaptive design (issue 13): >= 100 Hz closed-loop on every DOF within the
# at-rest noise budget.  Paper 000's law with lambda 900 1/s laterally and G_P, G_D
# placing each vertical loop's poles near 130-160 Hz (Z a little slower: it sets IA's
# noise), the observer at 100 Hz, and the law's error taken from the observer's pose
# instead of the measured one (controller.adaptive.estimated_pose): with the measured
# pose IA sat at the clamp (3.9 V rms); with the estimate 0.49 V.  The Z load estimate
# adapts 10x slower than the default's (gamma v3 3e4): at 3e5 this fast Z loop dropped
# a 250 g payload (sensor_range at 0.13 s).  The cost: from the Table II offsets X and
# theta overshoot 0.11 mm and 1.1 mrad (paper 000: 0.10, 0.33), as the fast PID's theta
# does.  scripts/reproduce_papers.py prints all of it.
#   maglevd sim --config configs/adaptive_fast.yaml --duration 1 --out fast.mcap
loop:
  rate_hz: 20000
controller:
  type: adaptive
  rates: observer
  observer:
    bandwidth_hz: [100, 100, 100, 100, 100]
  adaptive:
    lambda_x: 900.0
    lambda_theta: 900.0
    gp: [700000.0, 1000000.0, 1000000.0]
    gd: [1673.0, 2000.0, 2000.0]
    estimated_pose: true
    gamma:
      v3: 30000.0
