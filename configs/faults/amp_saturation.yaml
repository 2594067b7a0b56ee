# Fault scenario: The amplifier of stabilizer I1 sticks at its +9 V limit at t = 0.2 s.
# maglevd sim --config configs/faults/amp_saturation.yaml --duration 0.5 --out amp_saturation.mcap
scenario:
  description: The amplifier of stabilizer I1 sticks at its +9 V limit at t = 0.2
    s.
  expect_fault: coil_mismatch
  within_samples: 60
loop:
  rate_hz: 20000
controller:
  type: pid
sim:
  events:
  - t: 0.2
    kind: amp_saturation
    channel: 0
    value: 9.0
    duration: 1.0
