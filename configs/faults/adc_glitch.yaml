# Fault scenario: ADC channel 0 (h1) jumps by 3000 codes (0.9 mm) for 1 ms at t = 0.2 s: no carrier moves that far in one sample.
# maglevd sim --config configs/faults/adc_glitch.yaml --duration 0.5 --out adc_glitch.mcap
scenario:
  description: 'ADC channel 0 (h1) jumps by 3000 codes (0.9 mm) for 1 ms at t = 0.2
    s: no carrier moves that far in one sample.'
  expect_fault: sensor_jump
  within_samples: 1
loop:
  rate_hz: 20000
controller:
  type: pid
sim:
  events:
  - t: 0.2
    kind: adc_glitch
    channel: 0
    value: 3000.0
    duration: 0.001
