# Fault scenario: A 250 g payload falls off at t = 0.2 s: a disturbance, not a fault; the controller must ride it out inside the travel limits.
# maglevd sim --config configs/faults/payload_drop.yaml --duration 0.5 --out payload_drop.mcap
scenario:
  description: 'A 250 g payload falls off at t = 0.2 s: a disturbance, not a fault;
    the controller must ride it out inside the travel limits.'
  expect_fault: null
  within_samples: 0
loop:
  rate_hz: 20000
controller:
  type: pid
plant:
  payload_mass: 0.25
sim:
  events:
  - t: 0.2
    kind: payload_step
    channel: 0
    value: 0.0
