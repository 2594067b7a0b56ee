"""Reference pose: fixed offsets, reached at a limited rate, plus an optional
excitation on one DOF.

A change of the offsets (a gains change, the daemon parking the carrier on a
stop) is followed at most `rate` per second per DOF (m/s, rad/s; 0: at once,
a step).  The first sample starts at the offsets on a DOF without a rate, and
at the measured pose on one with a rate (a soft start: a stage released away
from its setpoint, as from paper 000's Table II offsets, is brought there at
that rate instead of by a step the coils cannot follow with a payload on).

Coordinated (sync = 1): every ramping DOF of one move ends at the same time,
the slowest one's, as a machine tool interpolates its axes (LinuxCNC's
coordinated moves).  Each magnet then travels a straight line to its
operating point instead of down on the faster DOF and back up on the slower
one.  But every DOF then also stops at once, and from the Table II offsets
with a payload that saturates IA (which lifts two magnets): off by default
(docs/controllers.md, Monte Carlo).  A move starts on the first sample and whenever the
offsets change; its start, goal and elapsed time are in `move`.

A ramp that ends at full speed asks the coils to stop the carrier at once:
with a payload on weak magnets that overshoots.  `decel` (0..1) ends each
ramp with a constant deceleration over that fraction of its time.  One that
starts at full speed asks them to set it moving at once: the first
milliseconds' rate error kicks the coils the wrong way (IA down, when a
payload needs it up), and `accel[i]` (0..1 per DOF, accel + decel <= 1)
starts DOF i's ramps with a constant acceleration over that fraction of
their time (coordinated DOFs then arrive together, on straight lines only
where their shares are equal).

Excitation (for closed-loop frequency responses): kind 1 = logarithmic chirp
from f0 to f1 Hz over the duration (equal time per decade, so the low
frequencies get as many periods as the high ones), kind 2 = sine at f0;
dof 0..4, -1 = none.
"""
import math

from hal.kernel_jit import kernel_jit

EXC_DOF, EXC_KIND, EXC_AMP, EXC_F0, EXC_F1, EXC_START, EXC_DURATION = range(7)
M_START, M_GOAL, M_ELAPSED = 0, 5, 10          # the move under way (COMMON_STATE's ref_move)
N_MOVE = 11
CHIRP, SINE = 1, 2


@kernel_jit
def profile(tau, accel, decel):
    """Fraction of a move done at tau (0..1 of its duration): a trapezoid of speed,
    accelerating over the first `accel` of the time, cruising, then decelerating
    to rest over the last `decel` (each 0: that end at full speed)."""
    if tau >= 1.0:
        return 1.0
    speed = 1.0 / (1.0 - 0.5 * accel - 0.5 * decel)
    if tau < accel:
        return speed * tau * tau / (2.0 * accel)
    if tau <= 1.0 - decel:
        return speed * (tau - 0.5 * accel)
    u = tau - (1.0 - decel)
    return speed * ((1.0 - decel) - 0.5 * accel + u - u * u / (2.0 * decel))


@kernel_jit
def profile_speed(tau, accel, decel):
    """d profile / d tau: the speed of the move at tau, in its fraction per unit of tau."""
    if tau >= 1.0 or tau < 0.0:
        return 0.0
    speed = 1.0 / (1.0 - 0.5 * accel - 0.5 * decel)
    if tau < accel:
        return speed * tau / accel
    if tau <= 1.0 - decel:
        return speed
    return speed * (1.0 - (tau - (1.0 - decel)) / decel)


@kernel_jit
def move_duration(move, rate, accel, decel, i):
    """Seconds DOF i's part of the move takes at its own rate (the cruise at
    `rate`, longer by its acceleration and the deceleration)."""
    if rate[i] <= 0.0:
        return 0.0
    return abs(move[M_GOAL + i] - move[M_START + i]) / rate[i] / (1.0 - 0.5 * accel[i] - 0.5 * decel)


@kernel_jit
def move_time(move, rate, sync, accel, decel, i):
    """Seconds DOF i's profile runs over: its own move_duration, or in a
    coordinated move (sync) the longest of every DOF's."""
    if not sync:
        return move_duration(move, rate, accel, decel, i)
    longest = 0.0
    for k in range(5):
        longest = max(longest, move_duration(move, rate, accel, decel, k))
    return longest


@kernel_jit
def move_rate(move, rate, sync, accel, decel, i):
    """DOF i's reference rate this sample along the move under way (m/s, rad/s), the
    slope of what reference() gave: 0 on a DOF that steps, before the move's first
    step and once it has arrived.  (Under an excitation the move does not advance,
    and the caller takes no rate.)"""
    if rate[i] <= 0.0 or move[M_ELAPSED] <= 0.0:
        return 0.0
    d = move_time(move, rate, sync, accel, decel, i)
    if d <= 0.0:
        return 0.0
    return (move[M_GOAL + i] - move[M_START + i]) * profile_speed(move[M_ELAPSED] / d, accel[i], decel) / d


@kernel_jit
def reference(t, ref0, exc, ref, rate, sync, accel, decel, dt, started, pose, move):
    """This sample's reference into ref.  move: float64[N_MOVE], the move under
    way: start[5], goal[5], elapsed (s); a new one starts on the first sample
    and whenever the offsets ref0 change."""
    dof = int(exc[EXC_DOF])
    moved = not started
    for i in range(5):
        if not started and rate[i] > 0.0 and dof < 0:
            ref[i] = pose[i]                    # the soft start
        elif not started or rate[i] <= 0.0 or dof >= 0:
            ref[i] = ref0[i]
        if move[M_GOAL + i] != ref0[i]:
            moved = True
    if moved:
        for i in range(5):
            move[M_START + i] = ref[i]
            move[M_GOAL + i] = ref0[i]
        move[M_ELAPSED] = 0.0
    if started and dof < 0:                     # along the move towards the offsets
        move[M_ELAPSED] += dt
        for i in range(5):
            if rate[i] > 0.0:
                d = move_time(move, rate, sync, accel, decel, i)
                f = profile(move[M_ELAPSED] / d, accel[i], decel) if d > 0.0 else 1.0
                ref[i] = move[M_START + i] + (move[M_GOAL + i] - move[M_START + i]) * f
    if dof < 0:
        return
    tau = t - exc[EXC_START]
    if tau < 0.0 or tau > exc[EXC_DURATION]:
        return
    f0, f1 = exc[EXC_F0], exc[EXC_F1]
    if int(exc[EXC_KIND]) == CHIRP:
        rate = math.log(f1 / f0) / exc[EXC_DURATION]        # f(tau) = f0 exp(rate tau)
        phase = 2.0 * math.pi * f0 * (math.exp(rate * tau) - 1.0) / rate
    else:
        phase = 2.0 * math.pi * f0 * tau
    ref[dof] += exc[EXC_AMP] * math.sin(phase)
