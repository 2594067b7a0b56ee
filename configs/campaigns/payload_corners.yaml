# 0.40 kg (90 % of the static limit) from every corner of paper 000's Table II
# offsets: the paper gives their magnitudes, not their signs, and configs/table2.yaml
# takes every one positive.  Each corner empty and loaded, per controller (128 runs),
# for the settling against the same corner empty (docs/controllers.md, Headroom).
#   maglevd campaign run configs/campaigns/payload_corners.yaml --out corners
#   maglevd campaign report corners
base: ../table2.yaml
duration_s: 0.5
seed: 2026
design:
  grid:
    controller.type: [pid, adaptive]
    plant.payload_mass: [0.0, 0.4]
    plant.initial.X: [5.5e-4, -5.5e-4]
    plant.initial.theta: [5.8e-3, -5.8e-3]
    plant.initial.Z: [4.5e-4, -4.5e-4]
    plant.initial.phi: [3.5e-3, -3.5e-3]
    plant.initial.psi: [3.35e-3, -3.35e-3]
spec:
  - fault == none                    # held from every corner (the 2x settling is per corner: its empty run)
