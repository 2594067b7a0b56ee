# Paper 000 Fig. 16 / Table II: the transient from rest at the largest initial
# offsets the stops allow on every DOF at once (the worst magnet 0.9 mm from its
# 1 mm stop, laterally and vertically).  Choose the controller on the command line:
#   maglevd sim --config configs/table2.yaml --controller adaptive --duration 0.5 --out t2.mcap
# With the 250 g payload of Fig. 18 use configs/table2_payload.yaml.
loop:
  rate_hz: 20000
controller:
  type: adaptive
plant:
  payload_mass: 0.0
  initial:
    X: 5.5e-4        # + a theta = 0.898 mm at magnets A, B
    theta: 5.8e-3
    Z: 4.5e-4        # + b2 phi + a psi = 0.896 mm at magnet C
    phi: 3.5e-3
    psi: 3.35e-3
