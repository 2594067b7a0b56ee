# The largest payload each controller holds from paper 000's Table II offsets: a grid of
# payloads per controller.  Compare with the static limit of the actuators
# (`maglevd report` / README "Campaigns": the payload at which the levitators reach
# their current limit).
#   maglevd campaign run configs/campaigns/payload_grid.yaml --out payload
base: ../table2.yaml                   # paper 000 Table II's initial offsets on all five DOFs
duration_s: 0.5
seed: 7
design:
  grid:
    controller.type: [pid, adaptive]
    plant.payload_mass: [0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
spec:
  - fault == none
  - steady_mean.Z >= -2.0e-5         # held at its reference, not resting on the vertical stop (1 mm)
  - steady_mean.Z <= 2.0e-5
  - settling_5pct_s.Z <= 0.3         # and there: settled, not sagging with IA at its limit (a NaN fails)
  - settling_5pct_s.psi <= 0.3
  - settling_5pct_s.X <= 0.1
