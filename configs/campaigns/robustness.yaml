# The +-20 % robustness Monte Carlo of every controller (issue 13): coil resistance and
# inductance per coil, magnet strength, a payload of 0-250 g, gap sensor offsets of
# +-20 um, a seed per run; from paper 000's Table II offsets.  Each controller keeps
# its nominal design (the plant changes, the gains and the observer's model do not).
#   maglevd campaign run configs/campaigns/robustness.yaml --out robustness
#   maglevd campaign report robustness
# The limits: at rest (the last 25 %) every channel's noise (rms about its mean: a
# payload's static current is load, not noise) <= 0.5 V and <= 2 % of the coil's current
# limit, never at the clamp, resolution <= 1 um and <= 0.02 mrad (true
# pose); the transient settles within 0.05 s (2 % band) with paper 000's overshoot.
base: ../table2.yaml
set:
  - plant.coil_resistance=[47.09, 47.09, 16.03, 8.017, 8.017]      # the nominal values, stated so they can vary
  - plant.coil_inductance=[0.03234, 0.03234, 0.007503, 0.003752, 0.003752]
duration_s: 0.8
seed: 2026
design:
  grid:
    controller.type: [pid, adaptive]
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
