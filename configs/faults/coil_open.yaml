# Fault scenario: Levitator coil IC opens at t = 0.2 s while it carries part of a 100 g payload.
# maglevd sim --config configs/faults/coil_open.yaml --duration 0.5 --out coil_open.mcap
scenario:
  description: Levitator coil IC opens at t = 0.2 s while it carries part of a 100
    g payload.
  expect_fault: coil_mismatch
  within_samples: 60
loop:
  rate_hz: 20000
controller:
  type: pid
plant:
  payload_mass: 0.1
sim:
  events:
  - t: 0.2
    kind: coil_open
    channel: 3
    value: 0.0
