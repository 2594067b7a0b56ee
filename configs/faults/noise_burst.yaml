# Fault scenario: Gap sensor 3 (h3) picks up 200 um rms of noise for 50 ms from t = 0.2 s.
# maglevd sim --config configs/faults/noise_burst.yaml --duration 0.5 --out noise_burst.mcap
scenario:
  description: Gap sensor 3 (h3) picks up 200 um rms of noise for 50 ms from t = 0.2
    s.
  expect_fault: sensor_jump
  within_samples: 20
loop:
  rate_hz: 20000
controller:
  type: pid
sim:
  events:
  - t: 0.2
    kind: noise_burst
    channel: 2
    value: 0.0002
    duration: 0.05
