# The largest payload each controller holds after the Table II offset in X: a grid of
# payloads per controller.  Compare with the static limit of the actuators
# (`maglevd report` / README "Campaigns": the payload at which the levitators reach
# their current limit).
#   maglevd campaign run configs/campaigns/payload_grid.yaml --out payload
base: ../default.yaml
set: [plant.initial.X=5.0e-4]
duration_s: 0.5
seed: 7
design:
  grid:
    controller.type: [pid, adaptive]
    plant.payload_mass: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
spec:
  - fault == none
  - settling_5pct_s.X <= 0.1
