"""One modal loop of the stage as discrete python-control systems, one DOF at a time.

    plant  y'' = a y + b i,  i' = wc (i_cmd - i)     (a = k/m, b = g/m per modal A;
           the current loop, paper 001 eq. 8-9 with its PI zero on the coil pole,
           as its closed loop at wc), zero-order hold at the loop period
    rates  the observer (controllers/rate_observer.py, on y and the measured i)
           or the velocity filter (controllers/velocity_filter.py, on y)
    law    u = kp e + z - kd y_dot_hat,  z' = ki e      (controllers/pid_law.py)

The controller K maps [y, i] to the modal command; the loop broken at the plant
input is L = -K G, where G maps the command to [y, i].  From these: gain and
phase margins and the -3 dB closed-loop bandwidth from the reference (read off
the frequency responses), and the rms command the sensor noise makes at rest
(the impulse response of noise -> command, summed in squares: white noise of
variance r per sample).
"""
import math

import control
import numpy as np

from maglevd.controllers.rate_observer import observer_gains


def plant(a, b, wc, dt):
    """G: command (modal A) -> [y, i], discrete (ZOH)."""
    ac = np.array([[0.0, 1.0, 0.0], [a, 0.0, b], [0.0, 0.0, -wc]])
    bc = np.array([[0.0], [0.0], [wc]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return control.c2d(control.ss(ac, bc, c, np.zeros((2, 1))), dt, method="zoh")


def observer_rates(ad, bd, gain, dt):
    """[y, i] -> [pose estimate, rate estimate]: x_k = M x_{k-1} + N i_k + L y_k, as the
    kernel does (predict with the measured current, correct with the pose)."""
    a = ad.reshape(3, 3)
    ilc = np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])
    m, n = ilc @ a, ilc @ bd
    # state s_k = x_{k-1}; outputs rows 0 and 1 of (M s + N i + L y)
    return control.ss(m, np.column_stack([gain, n]), m[0:2], np.column_stack([gain[0:2], n[0:2]]), dt)


def filter_rates(w, zeta, dt):
    """[y, i] -> [y, rate] from the semi-implicit state-variable filter (the current unused;
    the pose passes through: the filter gives no pose estimate to use)."""
    # vel+ = vel + (w^2 (y - pos) - 2 zeta w vel) dt;  pos+ = pos + vel+ dt;  output vel+
    av = np.array([[1.0 - 2 * zeta * w * dt, -w * w * dt]])          # vel+ from (vel, pos)
    a = np.vstack([av, [dt * av[0, 0], 1.0 + dt * av[0, 1]]])          # state (vel, pos)
    b = np.array([[w * w * dt, 0.0], [w * w * dt * dt, 0.0]])
    return control.ss(a, b, np.vstack([[0.0, 0.0], a[0]]), np.vstack([[1.0, 0.0], b[0]]), dt)


def pi_part(kp, ki, dt):
    """e -> kp e + z,  z_k = z_{k-1} + ki e_k dt (pid_law): what the reference goes through."""
    return control.ss([], [], [], [[kp]], dt) + control.ss([[1.0]], [[ki * dt]], [[1.0]], [[ki * dt]], dt)


def pid_controller(kp, ki, kd, rates, dt, estimated_pose=False):
    """K: [y, i] -> modal command, for a reference of zero (e = -y, or -y_hat with
    estimated_pose); the derivative acts on the rate estimate, not on the error."""
    pose = rates[0, :] if estimated_pose else control.ss([], [], [], [[1.0, 0.0]], dt)
    return -(pi_part(kp, ki, dt) * pose) - kd * rates[1, :]


def frequency_grid(dt, n=4000):
    """rad/s, log-spaced from 0.1 Hz to just below Nyquist."""
    return np.logspace(math.log10(2 * math.pi * 0.1), math.log10(0.999 * math.pi / dt), n)


def margins(loop, dt):
    """(gain margin up dB, gain margin down dB, phase margin deg) of the loop L from its
    frequency response: at each -180 deg crossing, |L| < 1 allows a gain increase
    of 1/|L|, |L| > 1 (a conditionally stable loop: the lateral DOFs are open-loop
    unstable) a decrease of |L|; the phase margin is the smallest at any |L| = 1.
    Read off the response rather than control.stability_margins, whose polynomial
    solve finds spurious crossings in the observer's near pole-zero cancellations."""
    w = frequency_grid(dt)
    resp = loop(np.exp(1j * w * dt))
    mag, ph = np.abs(resp), np.unwrap(np.angle(resp))
    up, down, pm = math.inf, math.inf, math.inf
    k180 = np.floor((ph + math.pi) / (2 * math.pi))          # which odd multiple of pi is below
    for i in np.nonzero(np.diff(k180))[0]:
        m = 0.5 * (mag[i] + mag[i + 1])
        if m < 1.0:
            up = min(up, -20 * math.log10(m))
        else:
            down = min(down, 20 * math.log10(m))
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        p = math.degrees(0.5 * (ph[i] + ph[i + 1]))
        pm = min(pm, abs((p + 180.0 + 180.0) % 360.0 - 180.0))
    return up, down, pm


def bandwidth_hz(t_ry, dt):
    """First frequency where |T| falls 3 dB below its value at 0.1 Hz."""
    w = frequency_grid(dt)
    mag = np.abs(t_ry(np.exp(1j * w * dt)))
    below = np.nonzero(mag < mag[0] * 10 ** (-3 / 20))[0]
    return w[below[0]] / (2 * math.pi) if below.size else math.inf


def loop_figures(a, b, kp, ki, kd, rates, wc, pose_noise, dt, estimated_pose=False):
    """{gm_up_db, gm_down_db, pm_deg, bandwidth_hz, rms_command, stable, noise_to_command} for one loop."""
    g = plant(a, b, wc, dt)
    k = pid_controller(kp, ki, kd, rates, dt, estimated_pose)
    up, down, pm = margins(-(k * g), dt)
    closed = control.feedback(g, k, sign=1)                 # plant-input disturbance -> [y, i]
    t_ry = closed[0, 0] * pi_part(kp, ki, dt)               # the reference enters as e = r - y
    noise_to_u = control.feedback(k, g, sign=1)[0, 0]        # noise on y -> command
    n = int(round(0.5 / dt))
    h = control.impulse_response(noise_to_u, timepts=np.arange(n) * dt).outputs * dt   # (its pulse is 1/dt high)
    return {"gm_up_db": up, "gm_down_db": down, "pm_deg": pm, "bandwidth_hz": bandwidth_hz(t_ry, dt),
            "rms_command": float(pose_noise * math.sqrt(np.sum(np.square(h)))),
            "stable": bool(np.all(np.abs(closed.poles()) < 1.0)), "noise_to_command": noise_to_u}


def coil_volts_per_amp(r, ind, k_a, wc, dt):
    """Amplifier volts per commanded coil ampere for an ideal current loop at wc:
    v = (R + L s) i / K_A with i = wc / (s + wc) i_cmd (paper 001 eq. 8-9)."""
    h = control.tf([ind * wc, r * wc], [k_a, k_a * wc])
    return control.c2d(h, dt, method="tustin")


def rates_model(config, j, dt):
    """The rate estimator the config selects, for DOF j, as a [y, i] -> rate system."""
    c = config["controller"]
    if c["rates"] == "observer":
        o = c["observer"]
        ad, bd, gain = observer_gains(o["accel_per_pose"], o["accel_per_u"], o["pose_noise"], o["bandwidth_hz"],
                                      o["bias_hz"], dt)
        return observer_rates(ad[j], bd[j], gain[j], dt)
    vf = c["velocity_filter"]
    return filter_rates(2 * math.pi * vf["frequency_hz"], vf["damping"], dt)


def pid_design_figures(config):
    """Per DOF the loop figures of the config's kinematic PID, and per coil the
    predicted rms amplifier volts at rest from the sensor noise (one loop at a time)."""
    c = config["controller"]
    pid = c["pid"]["kinematic"]
    estimated = c["rates"] == "observer" and c["observer"]["pose"] == "estimated"
    return design_figures(config, pid["kp"], pid["ki"], pid["kd"], estimated)


def adaptive_equivalent_pid(config):
    """(kp, ki, kd) per DOF of paper 000's adaptive law frozen at its initial
    estimates (the nominal model), as a PID on e = r - y (r = 0), in modal A:
      lateral (eq. 3.9):   u = -(b (lam^2 e' + 2 lam y') + a y + v),  e' = y - r
                           kp = b lam^2 + a + g_v, kd = 2 lam b, ki = g_v lam
      vertical (eq. 3.13): u = D_A y - D_B (G_P e' + G_D y') - v
                           kp = D_B G_P - D_A + g_v, kd = D_B G_D, ki = g_v Lam1
    with v' = g_v s, s = y' + lam e' (lam = Lam1 vertically): the disturbance
    estimate is the integrator, and its g_v y' share a proportional term.  The
    other estimates are held (their adaptation is not a linear loop) and the
    D_C cross terms left out, one loop at a time as for the PID."""
    from maglevd.controllers.adaptive import lam1
    a = config["controller"]["adaptive"]
    est, gamma = a["initial"], a["gamma"]
    kp, ki, kd = [], [], []
    for lam, k, b, v in ((a["lambda_x"], "a11", "b11", "v1"), (a["lambda_theta"], "a22", "b22", "v2")):
        kp.append(est[b] * lam * lam + est[k] + gamma[v])
        kd.append(2.0 * lam * est[b])
        ki.append(gamma[v] * lam)
    for i, name in enumerate(("Z", "phi", "psi")):
        gp, gd = a["gp"][i], a["gd"][i]
        lam = lam1(gp, gd)[0]
        db, da, g_v = est["DB_" + name], est["DA_" + name], gamma["v" + str(3 + i)]
        kp.append(db * gp - da + g_v)
        kd.append(db * gd)
        ki.append(g_v * lam)
    return kp, ki, kd


def adaptive_design_figures(config):
    """pid_design_figures for the adaptive law at its nominal estimates (adaptive_equivalent_pid)."""
    c = config["controller"]
    estimated = c["rates"] == "observer" and c["adaptive"]["estimated_pose"]
    return design_figures(config, *adaptive_equivalent_pid(config), estimated)


def design_figures(config, kp, ki, kd, estimated):
    """Per DOF the loop figures of modal PID gains kp, ki, kd (5 each) on the config's
    plant model, rate estimator and current loops, and per coil the predicted rms
    amplifier volts at rest from the sensor noise (one loop at a time)."""
    from maglevd.rt.kinematics import currents_from_modal
    c = config["controller"]
    dt = 1.0 / config["loop"]["rate_hz"]
    o, cl = c["observer"], c["current_loop"]
    wc = 2 * math.pi * cl["bandwidth_hz"]
    loops = [loop_figures(o["accel_per_pose"][j], o["accel_per_u"][j], kp[j], ki[j], kd[j],
                          rates_model(config, j, dt), wc, o["pose_noise"][j], dt, estimated) for j in range(5)]
    t_inv = np.zeros((5, 5))
    for j in range(5):
        u = np.zeros(5)
        u[j] = 1.0
        currents_from_modal(u, t_inv[:, j])
    n = int(round(0.5 / dt))
    volts = []
    for coil in range(5):
        hv = coil_volts_per_amp(cl["coil_resistance"][coil], cl["coil_inductance"][coil], cl["amplifier_gain"], wc,
                                dt)
        var = 0.0
        for j in range(5):
            if t_inv[coil, j] == 0.0:
                continue
            h = control.impulse_response(loops[j]["noise_to_command"] * hv, timepts=np.arange(n) * dt).outputs * dt
            var += (t_inv[coil, j] * o["pose_noise"][j]) ** 2 * np.sum(np.square(h))
        volts.append(math.sqrt(var))
    return loops, volts
