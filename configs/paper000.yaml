# Paper 000 §IV-A design constants for the adaptive controller, as printed:
# lambda1 = 100, lambda2 = 80, G_P = diag(300, 200, 200), G_D = diag(30, 20, 20).
# Note: s^2 + 30 s + 300 has complex roots although eq. 3.15 asks for real ones;
# maglevd then takes Lam1 = G_D / 2 (the real part) for S = E' + Lam1 E.
# The rest of the scenario is configs/table2.yaml.
loop:
  rate_hz: 20000
controller:
  type: adaptive
  adaptive:
    lambda_x: 100
    lambda_theta: 80
    gp: [300, 200, 200]
    gd: [30, 20, 20]
plant:
  initial:
    X: 5.5e-4
    theta: 5.8e-3
    Z: 4.5e-4
    phi: 3.5e-3
    psi: 3.35e-3
