"""The control cycle: read ADC -> pose -> controller -> write DAC -> sample row.

One compiled function with no Python inside; the card's kernels and the
controller's step arrive as arguments (numba first-class functions), so the
cycle knows neither the simulator nor any particular controller.

    io   = (conv, adc_zero_v, adc_scale, geometry)     card scaling, sensor geometry
    buf  = (adc_codes, si, pose, amp_volts, dac_codes, aux)   preallocated scratch
    ctrl = (gains, state)

These two entry points are compiled once per process (cache=False): numba's
cache keys a function that takes dispatchers by their identity, and its index
file breaks when a later process re-saves such keys.  Every kernel they call is
cached, so the per-process compile only links and specialises (about 1-3 s),
done during warm-up before the loop is armed.
"""
from numba import njit

from hal.channels import adc_codes_to_si, volts_to_dac_codes
from maglevd.kinematics import pose_from_gaps


@njit(cache=False, nogil=True)
def controller_outputs(control, io, ctrl, adc, si, pose, volts, dac, t):
    """ADC codes -> SI -> pose -> controller -> DAC codes: the part of the cycle
    that `maglevd replay --verify` re-runs on logged ADC codes."""
    conv, adc_zero, adc_scale, geometry = io
    gains, state = ctrl
    adc_codes_to_si(adc, conv, adc_zero, adc_scale, si)
    pose_from_gaps(si[0:5], geometry, pose)
    control(t, pose, si[5:10], gains, state, volts)
    volts_to_dac_codes(volts, conv, dac)


@njit(cache=False, nogil=True)
def control_cycle(read_adc, write_dac, control, dev, io, ctrl, buf, t, seq, row):
    """One sample at time t; the sample is written into row."""
    gains, state = ctrl
    adc, si, pose, volts, dac, aux = buf
    read_adc(dev, t, adc, aux)
    controller_outputs(control, io, ctrl, adc, si, pose, volts, dac, t)
    write_dac(dev, t, dac)
    n_adc, n_dac, n_aux = adc.shape[0], dac.shape[0], aux.shape[0]
    row[0] = t
    row[1] = seq
    c = 2
    for j in range(n_adc):
        row[c + j] = adc[j]
    c += n_adc
    for k in range(n_dac):
        row[c + k] = dac[k]
    c += n_dac
    for i in range(5):
        row[c + i] = pose[i]
        row[c + 5 + i] = si[5 + i]
    c += 10
    for j in range(n_aux):
        row[c + j] = aux[j]
    c += n_aux
    for j in range(state.shape[0]):
        row[c + j] = state[j]


@njit(cache=False, nogil=True)
def recompute_dac(control, io, ctrl, adc_codes, t, buf, dac_out):
    """DAC codes the controller gives for logged ADC codes adc_codes[k] at times t[k]."""
    adc, si, pose, volts, dac, aux = buf
    for k in range(adc_codes.shape[0]):
        for j in range(adc.shape[0]):
            adc[j] = adc_codes[k, j]
        controller_outputs(control, io, ctrl, adc, si, pose, volts, dac, t[k])
        for j in range(dac.shape[0]):
            dac_out[k, j] = dac[j]


@njit(cache=False, nogil=True)
def run_lockstep(read_adc, write_dac, control, dev, io, ctrl, buf, rate_hz, first_seq, rows):
    """rows.shape[0] cycles at t = seq / rate_hz: the simulated clock, no waiting."""
    for k in range(rows.shape[0]):
        seq = first_seq + k
        control_cycle(read_adc, write_dac, control, dev, io, ctrl, buf, seq / rate_hz, seq, rows[k])
