# The +-20 % robustness Monte Carlo of the fast adaptive design, configs/adaptive_fast.yaml: the box, the
# limits and the seed of robustness.yaml (which runs the default designs), 250 runs, from
# paper 000's Table II offsets (stated here: the design file has none).
#   maglevd campaign run configs/campaigns/robustness_adaptive_fast.yaml --out robustness_adaptive_fast
#   maglevd campaign report robustness_adaptive_fast
base: ../adaptive_fast.yaml
set:
  - plant.coil_resistance=[47.09, 47.09, 16.03, 8.017, 8.017]      # the nominal values, stated so they can vary
  - plant.coil_inductance=[0.03234, 0.03234, 0.007503, 0.003752, 0.003752]
  - plant.initial.X=5.5e-4         # configs/table2.yaml's offsets
  - plant.initial.theta=5.8e-3
  - plant.initial.Z=4.5e-4
  - plant.initial.phi=3.5e-3
  - plant.initial.psi=3.35e-3
duration_s: 0.8
seed: 2026
design:
  grid:
    controller.type: [adaptive]
  random:
    n: 250
    sampler: lhs
    keys:
      plant.coil_resistance[0]: {relative: 0.20}
      plant.coil_resistance[1]: {relative: 0.20}
      plant.coil_resistance[2]: {relative: 0.20}
      plant.coil_resistance[3]: {relative: 0.20}
      plant.coil_resistance[4]: {relative: 0.20}
      plant.coil_inductance[0]: {relative: 0.20}
      plant.coil_inductance[1]: {relative: 0.20}
      plant.coil_inductance[2]: {relative: 0.20}
      plant.coil_inductance[3]: {relative: 0.20}
      plant.coil_inductance[4]: {relative: 0.20}
      plant.magnet_br: {relative: 0.20}
      plant.payload_mass: {uniform: [0.0, 0.25]}
      plant.sensor_offsets[0]: {uniform: [-2.0e-5, 2.0e-5]}
      plant.sensor_offsets[1]: {uniform: [-2.0e-5, 2.0e-5]}
      plant.sensor_offsets[2]: {uniform: [-2.0e-5, 2.0e-5]}
      plant.sensor_offsets[3]: {uniform: [-2.0e-5, 2.0e-5]}
      plant.sensor_offsets[4]: {uniform: [-2.0e-5, 2.0e-5]}
spec:
  - fault == none
  - rest_noise_voltage_V.I1 <= 0.5
  - rest_noise_voltage_V.I2 <= 0.5
  - rest_noise_voltage_V.IA <= 0.5
  - rest_noise_voltage_V.IC <= 0.5
  - rest_noise_voltage_V.ID <= 0.5
  - rest_peak_voltage_V.I1 < 8.99
  - rest_peak_voltage_V.I2 < 8.99
  - rest_peak_voltage_V.IA < 8.99
  - rest_peak_voltage_V.IC < 8.99
  - rest_peak_voltage_V.ID < 8.99
  - rest_noise_current_A.I1 <= 0.018
  - rest_noise_current_A.I2 <= 0.018
  - rest_noise_current_A.IA <= 0.054
  - rest_noise_current_A.IC <= 0.108
  - rest_noise_current_A.ID <= 0.108
  - resolution_rms.X <= 1.0e-6
  - resolution_rms.Z <= 1.0e-6
  - resolution_rms.theta <= 2.0e-5
  - resolution_rms.phi <= 2.0e-5
  - resolution_rms.psi <= 2.0e-5
  - settling_2pct_s.X <= 0.05
  - settling_2pct_s.theta <= 0.05
  - settling_2pct_s.Z <= 0.05
  - settling_2pct_s.phi <= 0.05
  - settling_2pct_s.psi <= 0.05
  - overshoot.X <= 1.0e-4
  - overshoot.theta <= 3.3e-4
  - overshoot.Z <= 1.5e-4
  - overshoot.phi <= 1.9e-4
