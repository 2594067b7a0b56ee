# Fault scenario: Gap sensor 1 (h1) loses its signal at t = 0.2 s and reads 0 V.
# maglevd sim --config configs/faults/sensor_dropout.yaml --duration 0.5 --out sensor_dropout.mcap
scenario:
  description: 'Gap sensor 1 (h1) loses its signal at t = 0.2 s and reads 0 V: the step to 0 V is
    itself an impossible 1 mm jump, caught in the first sample (sensor_range would confirm
    it 4 samples later).'
  expect_fault: sensor_jump
  within_samples: 1
loop:
  rate_hz: 20000
controller:
  type: pid
sim:
  events:
  - t: 0.2
    kind: sensor_dropout
    channel: 0
    value: 0.0
    duration: 1.0
