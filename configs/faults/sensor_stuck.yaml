# Fault scenario: Gap sensor 2 (h2) freezes at t = 0.2 s: its code stops changing (a live sensor's noise moves it nearly every sample).
# maglevd sim --config configs/faults/sensor_stuck.yaml --duration 0.5 --out sensor_stuck.mcap
scenario:
  description: 'Gap sensor 2 (h2) freezes at t = 0.2 s: its code stops changing (a
    live sensor''s noise moves it nearly every sample).'
  expect_fault: sensor_stuck
  within_samples: 201
loop:
  rate_hz: 20000
controller:
  type: pid
sim:
  events:
  - t: 0.2
    kind: sensor_stuck
    channel: 1
    value: 0.0
    duration: 1.0
