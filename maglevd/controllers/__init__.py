"""Controller kernels.  Each module has a numba kernel

    step(t, pose, coil_currents, gains, state, amp_volts)

that reads the sample time (s), the measured pose (m, rad) and coil currents
(A), its flat gain and state arrays (layouts GAINS and STATE), and writes the
five amplifier input voltages; and fill_gains(config, gains).  Modules:
zero_current (none), pid_kinematic, pid_naive, adaptive; registry picks one.
The control math lives in *_law.py; stages.py holds what they share.
"""
