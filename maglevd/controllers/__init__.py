"""Controller kernels.  Each is a numba function

    step(pose, coil_currents, gains, state, dt, amp_volts)

that reads the measured pose (m, rad), the measured coil currents (A), its
gains and its state arrays, and writes the five amplifier input voltages.
"""
