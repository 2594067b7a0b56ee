# A +-20 % robustness Monte Carlo of every controller: a warm coil (copper resistivity,
# i.e. coil resistance, +-20 %), the magnets +-10 %, a payload up to 0.2 kg, gap sensor
# offsets; each controller keeps its nominal design (the plant changes, the gains do not).
#   maglevd campaign run configs/campaigns/robustness.yaml --out robustness
#   maglevd campaign report robustness
base: ../default.yaml
set: [plant.initial.X=5.0e-4]          # the Table II transient: 0.5 mm off in X
duration_s: 0.5
seed: 2026
design:
  grid:
    controller.type: [pid, adaptive]
  random:
    n: 100
    sampler: lhs
    keys:
      plant.copper_resistivity: {relative: 0.20}
      plant.magnet_br: {relative: 0.10}
      plant.payload_mass: {uniform: [0.0, 0.2]}
      plant.sensor_offsets[0]: {normal: [0.0, 2.0e-6]}
spec:
  - fault == none
  - steady_mean.Z >= -2.0e-5         # held at its reference, not resting on the vertical stop (1 mm)
  - steady_mean.Z <= 2.0e-5
  - settling_5pct_s.X <= 0.1
  - resolution_rms.X <= 2.0e-6
  - rest_rms_voltage_V.I1 <= 5.0
