# PID bandwidth against control effort: the X loop's gains (kinematic partition) one
# at a time around nominal (+-30 %), each with 4 noise seeds: how fast X settles
# against the noise the coils see at rest.
#   maglevd campaign run configs/campaigns/pid_effort.yaml --out pid_effort
base: ../default.yaml
set: [controller.type=pid, plant.initial.X=5.0e-4]
duration_s: 0.5
seed: 3
design:
  one_at_a_time:
    controller.pid.kinematic.kp[0]: {relative: 0.3}
    controller.pid.kinematic.kd[0]: {relative: 0.3}
  seeds: 4
spec:
  - fault == none
  - settling_5pct_s.X <= 0.1
  - rest_rms_voltage_V.I1 <= 5.0
