"""Chen-Wang-Fu adaptive control laws (paper 000 §III), on modal inputs u1..u5.

Lateral, for X (d = 0) and theta (d = 1), eq. 3.9-3.12 and 3.17:
    zeta = lam^2 e + 2 lam e_dot,  s = e_dot + lam e
    u    = -(b_hat zeta + a_hat y + v_hat)
    a_hat' = g1 y s,  b_hat' = g2 s zeta,  v_hat' = g3 s
Vertical, for E = (Z, phi, psi), eq. 3.13-3.18:
    N = G_P E + G_D E_dot,  S = E_dot + Lam1 E   (s^2 + G_D s + G_P = (s + Lam1)(s + Lam2))
    U = D_A_hat E - D_B_hat N - D_C_hat H - v_hat,  H = (X, theta, u1 Z, u2 Z, u1 phi, u2 phi, u1 psi, u2 psi)
    D_A_hat' = -G_A S E^T,  D_B_hat' = G_B S N^T,  D_C_hat' = G_C S H^T,  v_hat' = G_v S
(diagonal D_A, D_B; D_C with the sparsity of eq. 3.8).  e and E are errors
from the reference; the plant's own terms (a y, D_A E, H) use the pose itself.

Beyond the paper, each selectable and off for the paper's exact laws:
  projection  b_hat and D_B_hat never fall below `projection` x their initial
              value (their signs are known; 0 turns it off)
  sigma       sigma-modification: every estimate leaks towards its initial
              value at rate sigma (1/s), which bounds drift under noise
  dead_zone   no adaptation while |s| is below dead_zone (per DOF)
  hold_when_saturated
              no adaptation on a DOF whose last command the coils could not
              deliver (`excess`, from the allocation) when it would push the
              command further that way: the error then is the actuators'
              limit, and adapting on it learns a plant that is not there.  Every
              estimate's update moves u by -s x (a square) x gamma dt (u1, u2:
              -(b zeta + a y + v); u3..u5: D_A E - D_B N - D_C H - v), so the
              rule is: hold while s x excess < 0.  Adaptation that brings the
              command back goes on (a freeze in both directions held a frozen
              load estimate at the limit and drove the carrier onto a stop with
              the paper's gains).  Not covered: a lateral estimate's change
              moves u1, u2 and so a held vertical DOF's D_C H terms (second
              order); a held DOF's estimates do not leak (sigma) either.  From the Table II offsets with 0.4 kg, IA at its limit for
              80 ms had sent psi 6 mrad past zero, and it had not settled after
              0.5 s while the estimates relaxed; with 0.35 kg it settled in
              0.19 s, 0.07 s with the hold (docs/controllers.md, Headroom)
  load_gain   Z's load estimate v_hat3 adapts at load_gain x G_v (the caller's
              multiple: adaptive.load_gain_scale, 3 at the release relaxing to
              1; 1 is the paper's law), so the payload is learnt fast while the
              loop at rest keeps the design's margins (docs/controllers.md,
              "Slower Z ramps, and a load estimate that starts fast")
"""
from hal.kernel_jit import kernel_jit

# estimate vector (state) layout, 27 values
EST_LATERAL = 0        # a11, b11, v1, a22, b22, v2
EST_DA = 6             # D_A diagonal (Z, phi, psi)
EST_DB = 9             # D_B diagonal
EST_V = 12             # v3, v4, v5
EST_DC = 15            # a31 a32 | a41 a42 a43 a45 a46 a47 a48 a49 | a51 a52
N_EST = 27
ESTIMATE_NAMES = ("a11", "b11", "v1", "a22", "b22", "v2", "DA_Z", "DA_phi", "DA_psi", "DB_Z", "DB_phi", "DB_psi",
                  "v3", "v4", "v5", "a31", "a32", "a41", "a42", "a43", "a45", "a46", "a47", "a48", "a49",
                  "a51", "a52")

# per-parameter gain layout mirrors the estimates: gamma[k] adapts est[k]
# law parameters, 19 values
LAW_LAM = 0            # lam for X, theta
LAW_GP = 2             # G_P diag
LAW_GD = 5             # G_D diag
LAW_LAM1 = 8           # Lam1 diag (a root of s^2 + G_D s + G_P)
LAW_PROJECTION = 11    # floor of b_hat, D_B_hat as a fraction of their initial values; 0 = off
LAW_SIGMA = 12         # 1/s
LAW_DEAD_ZONE = 13     # 5 values, on |s| per DOF
LAW_HOLD_SATURATED = 18   # 1: no adaptation on a DOF that pushes its undeliverable command further (`excess`)
N_LAW = 19


@kernel_jit
def _adapt(est, k, rate, gamma, est0, sigma, dt, active):
    if active:
        est[k] += dt * (gamma[k] * rate - sigma * (est[k] - est0[k]))


@kernel_jit
def adaptive_law(pose, vel, ref, law, gamma, est0, est, dt, s_out, u, excess, mass_ratio, load_gain):
    """Modal commands u[0:5] from the pose, its rates and the reference; updates
    the estimates est (27) in place; the sliding variables go to s_out (5).
    excess: 5 floats, the last sample's command minus what the coils delivered
    (allocation.modal_component; used with LAW_HOLD_SATURATED).  mass_ratio: the
    carrier's mass over the nominal one as known from elsewhere (1: the law's own
    b_hat alone), multiplying X's b_hat zeta term (b_hat11 is mass / force constant)."""
    sigma = law[LAW_SIGMA]
    hold = law[LAW_HOLD_SATURATED] != 0.0
    # ---- lateral: X and theta, eq. 3.9 and 3.17
    for d in range(2):
        lam = law[LAW_LAM + d]
        e = pose[d] - ref[d]
        e_dot = vel[d]
        zeta = lam * lam * e + 2.0 * lam * e_dot
        s = e_dot + lam * e
        s_out[d] = s
        k = EST_LATERAL + 3 * d
        b = est[k + 1] * mass_ratio if d == 0 else est[k + 1]
        u[d] = -(b * zeta + est[k] * pose[d] + est[k + 2])
        active = abs(s) >= law[LAW_DEAD_ZONE + d] and not (hold and s * excess[d] < 0.0)
        _adapt(est, k, pose[d] * s, gamma, est0, sigma, dt, active)
        _adapt(est, k + 1, s * zeta, gamma, est0, sigma, dt, active)
        _adapt(est, k + 2, s, gamma, est0, sigma, dt, active)
    # ---- vertical: Z, phi, psi, eq. 3.13 and 3.18
    u1, u2 = u[0], u[1]
    X, th, Z, ph, ps = pose[0], pose[1], pose[2], pose[3], pose[4]
    h0, h1, h2, h3, h4, h5, h6, h7 = X, th, u1 * Z, u2 * Z, u1 * ph, u2 * ph, u1 * ps, u2 * ps
    dc = EST_DC
    hz = est[dc] * h4 + est[dc + 1] * h5
    hphi = (est[dc + 2] * h0 + est[dc + 3] * h1 + est[dc + 4] * h2 + est[dc + 5] * h3
            + est[dc + 6] * h4 + est[dc + 7] * h5 + est[dc + 8] * h6 + est[dc + 9] * h7)
    hpsi = est[dc + 10] * h4 + est[dc + 11] * h5
    dch = (hz, hphi, hpsi)
    for i in range(3):
        d = 2 + i
        e = pose[d] - ref[d]
        e_dot = vel[d]
        n = law[LAW_GP + i] * e + law[LAW_GD + i] * e_dot
        s = e_dot + law[LAW_LAM1 + i] * e
        s_out[d] = s
        u[d] = est[EST_DA + i] * pose[d] - est[EST_DB + i] * n - dch[i] - est[EST_V + i]
        active = abs(s) >= law[LAW_DEAD_ZONE + d] and not (hold and s * excess[d] < 0.0)
        _adapt(est, EST_DA + i, -pose[d] * s, gamma, est0, sigma, dt, active)
        _adapt(est, EST_DB + i, s * n, gamma, est0, sigma, dt, active)
        _adapt(est, EST_V + i, s * load_gain if i == 0 else s, gamma, est0, sigma, dt, active)
        if i == 0:
            _adapt(est, dc, s * h4, gamma, est0, sigma, dt, active)
            _adapt(est, dc + 1, s * h5, gamma, est0, sigma, dt, active)
        elif i == 1:
            for j, hj in enumerate((h0, h1, h2, h3, h4, h5, h6, h7)):
                _adapt(est, dc + 2 + j, s * hj, gamma, est0, sigma, dt, active)
        else:
            _adapt(est, dc + 10, s * h4, gamma, est0, sigma, dt, active)
            _adapt(est, dc + 11, s * h5, gamma, est0, sigma, dt, active)
    # ---- projection: the signs of b11, b22 and D_B are known (positive)
    if law[LAW_PROJECTION] > 0.0:
        for k in (EST_LATERAL + 1, EST_LATERAL + 4, EST_DB, EST_DB + 1, EST_DB + 2):
            floor = law[LAW_PROJECTION] * est0[k]
            if est[k] < floor:
                est[k] = floor
