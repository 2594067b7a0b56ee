# Kinematic PID designed for ~100 Hz closed-loop bandwidth (python scripts/design_gains.py --f-pid 100).
# Small-signal bandwidth 113-122 Hz; from the table2 offsets it saturates and overshoots more than the 60 Hz defaults.
# On the observer defaults it sits at 0.61 V rms on IA at rest (scripts/reproduce_papers.py); configs/pid_fast.yaml is the quiet fast design.
loop:
  rate_hz: 20000
controller:
  type: pid
  partition: kinematic
  pid:
    kinematic:
      kp: [26955, 4222.2, 1.0545e+06, 50287, 1.0694e+05]
      ki: [3.1701e+06, 4.971e+05, 1.2444e+08, 5.9352e+06, 1.2611e+07]
      kd: [61.564, 9.6536, 2416.6, 115.26, 244.9]
    naive:
      kp: [19485, 4.2729e+05, 19485, 3.3127e+05, 3.4474e+05]
      ki: [2.2928e+06, 5.0428e+07, 2.2928e+06, 3.9081e+07, 4.067e+07]
      kd: [44.526, 979.31, 44.526, 758.95, 789.81]
