# maglevd default configuration: the simulated stage at 20 kHz under the adaptive
# controller (paper 000), levitating.  Open loop is configs/open_loop.yaml.
# Every key and its default is listed by `maglevd config --config configs/default.yaml`;
# units are SI unless the key names them (rate_hz, range_v).
loop:
  rate_hz: 20000

controller:
  type: adaptive        # adaptive or pid levitate; none (0 V on every coil, the carrier falls) only explicitly

hal:
  backend: sim

plant:
  payload_mass: 0.0     # kg
  initial:              # initial pose (m, rad), deviations from the operating point
    X: 1.0e-5
    theta: 0.0
    Z: 0.0
    phi: 0.0
    psi: 0.0

sim:
  substeps: 1           # RK4 steps per loop period
  magnetics: per_step   # the magnetic forces once per RK4 step (scripts/bench_campaign.py: the accuracy)
  seed: 0
  events: []            # e.g. {t: 0.5, kind: payload_step, value: 0.25}

log:
  compression: zstd
  chunk_samples: 2000
