"""The fields every current-commanding controller's gains and state start with
(maglevd.rt.array_layout.ArrayLayout); each controller extends them."""
from maglevd.rt.array_layout import ArrayLayout

# gains every current-commanding controller has (SI; modal units are paper 000's u)
COMMON_GAINS = ArrayLayout([
    ("dt", 1),                  # s, loop period
    ("vel_w", 1),               # rad/s, velocity filter natural frequency
    ("vel_zeta", 1),            # velocity filter damping
    ("cur_kp", 5),              # V/A, current loop proportional gain per coil
    ("cur_ki", 5),              # V/(A s), current loop integral gain
    ("cur_ff", 5),              # V/A, current feedforward (R / K_A)
    ("v_clamp", 1),             # V, amplifier input limit
    ("i_max", 5),               # A, current command limit per coil
    ("ref", 5),                 # reference pose (m, rad)
    ("exc", 7),                 # excitation: dof, kind, amplitude, f0, f1, start, duration
    ("ref_rate", 5),            # m/s, rad/s: the reference follows a change at most this fast; 0 = a step
    ("ref_sync", 1),            # 1: every DOF's ramp of one move ends together (reference.py)
    ("ref_accel", 5),           # per DOF, fraction of a ramp's time spent accelerating from rest at its start
    ("ref_decel", 1),           # fraction of a ramp's time spent decelerating to rest at its end
    ("rates", 1),               # pose rates from: 0 the velocity filter, 1 the observer (rate_observer)
    ("obs_ad", 45),             # observer: discrete model per DOF (3x3, row-major)
    ("obs_bd", 15),             # observer: input column per DOF (per measured modal A)
    ("obs_l", 15),              # observer: steady-state Kalman gain per DOF
    ("obs_noise_z", 3),         # observer: Z's pose noise variance r and process noise q_a, q_d per sample
    ("obs_p0_z", 6),            # observer: Z's start-up covariance (upper triangle); 0: steady-state from the start
    ("obs_ff", 5),              # observer: load feedforward -d/b per DOF, 1/b (modal A per m/s^2); 0 = off
    ("obs_mass", 5),            # 1: the observer's input on this DOF, and the PID's command, on the carrier's mass
    ("alloc_w", 5),             # allocation weights per modal DOF; all 0 = clip each coil alone (allocation)
])

# state every current-commanding controller has
COMMON_STATE = ArrayLayout([
    ("pose_f", 5),              # velocity filter position state
    ("vel", 5),                 # estimated pose rates
    ("ref", 5),                 # reference pose this sample
    ("u", 5),                   # modal command (paper 000 u1..u5, A)
    ("i_cmd", 5),               # coil current commands (A)
    ("cur_int", 5),             # current loop integrators (V)
    ("run_s", 1),               # s this controller has run: 0 until its first sample initialises the filters
    ("obs", 15),                # observer estimates per DOF: pose, rate, acceleration bias
    ("obs_cov_z", 6),           # observer: Z's covariance (upper triangle) while it starts; 0 after
    ("ref_move", 11),           # the reference's move under way: start (5), goal (5), elapsed s (reference.M_*)
])
