# Which of the Monte Carlo's parameters matters most for psi's settling under the
# adaptive law (configs/campaigns/robustness.yaml varies them all at once): each at
# nominal -delta and +delta, the others nominal, from paper 000's Table II offsets
# with a 150 g payload on; four noise seeds per point.
#   maglevd campaign run configs/campaigns/robustness_tornado.yaml --out tornado
#   maglevd campaign plot tornado -o tornado.png --metric settling_2pct_s.psi
base: ../table2.yaml
set:
  - controller.type=adaptive
  - plant.payload_mass=0.15
  - plant.coil_resistance=[47.09, 47.09, 16.03, 8.017, 8.017]
  - plant.coil_inductance=[0.03234, 0.03234, 0.007503, 0.003752, 0.003752]
duration_s: 0.8
seed: 11
design:
  one_at_a_time:
    plant.magnet_br: {relative: 0.20}
    plant.payload_mass: {delta: 0.10}
    plant.coil_resistance[2]: {relative: 0.20}
    plant.coil_inductance[2]: {relative: 0.20}
    plant.coil_resistance[3]: {relative: 0.20}
    plant.sensor_offsets[0]: {delta: 2.0e-5}
    plant.sensor_offsets[4]: {delta: 2.0e-5}
  seeds: 4
spec:
  - fault == none
  - settling_2pct_s.psi <= 0.05
  - settling_2pct_s.Z <= 0.05
