"""The control cycle: read ADC -> pose -> controller -> write DAC -> sample row.

One compiled function with no Python inside.  `make_cycle(read_adc,
write_dac, control)` builds the cycle's kernels around a card's kernels and a
controller's step, which they call as frozen globals (closure variables), so
the cycle knows neither the simulator nor any particular controller, and the
entry points built on it can be cached (maglevd.rt.entry; kernels passed as
run-time arguments instead would make numba compile them in every process).

    io   = (conv, adc_zero_v, adc_scale, geometry)     card scaling, sensor geometry
    buf  = (adc_codes, si, pose, amp_volts, dac_codes, aux)   preallocated scratch
    ctrl = (gains, state)
    safety = (limits, state)                          maglevd.safety.monitor
"""
import math
from types import SimpleNamespace

from numba import njit

from hal.kernel_jit import INLINE_OPTIONS, KERNEL_OPTIONS, kernel_jit

from hal.channels import ADC_LSB, adc_codes_to_si, volts_to_dac_codes
from maglevd.rt.kinematics import pose_from_gaps
from maglevd.safety import faults
from maglevd.safety.monitor import S_LATCH, SAFE_CODE, latch, outputs_safe, safety_step
from maglevd.safety.park import park_outputs, park_shift


def closure_jit(tag, inline=False):
    """hal.kernel_jit's options (inline: inlined_kernel_jit's), uncached, for a closure, its qualified name made unique by tag: numba
    names compiled code by module and qualified name, and two cached entry
    modules whose closures had the same name would resolve each other's symbols
    once both are loaded in one process."""
    def jit(f):
        f.__qualname__ = f"{f.__qualname__}[{tag}]"
        return njit(**{**(INLINE_OPTIONS if inline else KERNEL_OPTIONS), "cache": False})(f)
    return jit


def make_cycle(read_adc, write_dac, control, tag):
    """controller_outputs, control_cycle, recompute_dac and run_lockstep for these
    kernels (read_adc and write_dac may be None where only recompute_dac is used);
    tag: unique for this set of kernels (maglevd.rt.entry passes its module name)."""
    jit = closure_jit(tag)
    inlined = closure_jit(tag, inline=True)        # inlined where called: hal.kernel_jit

    @inlined
    def controller_outputs(io, ctrl, safety, adc, si, pose, volts, dac, t, seq):
        """ADC codes -> SI -> pose -> controller -> safety -> DAC codes: the part of
        the cycle that `maglevd replay --verify` re-runs on logged ADC codes.
        Returns the safety monitor's latched fault code; while it is set the DAC
        codes are the safe state (0 V), after a park where the fault allows one
        (maglevd.safety.park)."""
        conv, adc_zero, adc_scale, geometry = io
        gains, state = ctrl
        limits, sstate = safety
        adc_codes_to_si(adc, conv, adc_zero, adc_scale, si)
        pose_from_gaps(si[0:5], geometry, pose)
        shift = park_shift(limits, sstate, t)      # 0, or parking after a fault: steer X onto its stop
        pose[0] -= shift
        control(t, pose, si[5:10], gains, state, volts)
        pose[0] += shift
        volts_to_dac_codes(volts, conv, dac)
        fault = safety_step(adc, conv[ADC_LSB], si, pose, volts, limits, sstate, seq, t)
        if fault != 0 and not park_outputs(limits, sstate, pose[0], t):
            for k in range(dac.shape[0]):
                dac[k] = SAFE_CODE
            outputs_safe(sstate)
        return fault

    @inlined
    def control_cycle(dev, io, ctrl, safety, buf, t, seq, row):
        """One sample at time t; the sample is written into row; returns the fault code."""
        gains, state = ctrl
        adc, si, pose, volts, dac, aux = buf
        err = read_adc(dev, t, adc, aux)
        if err != 0:                                # the card refused: nothing it read is trusted
            latch(safety[1], faults.CARD_IO, err, seq)
        fault = controller_outputs(io, ctrl, safety, adc, si, pose, volts, dac, t, seq)
        if err != 0 or int(safety[1][S_LATCH]) == faults.CARD_IO:
            fault = faults.CARD_IO                 # with the safety checks off too
            for k in range(dac.shape[0]):
                dac[k] = SAFE_CODE
            outputs_safe(safety[1])
        if write_dac(dev, t, dac) != 0:
            latch(safety[1], faults.CARD_IO, -1, seq)
            fault = faults.CARD_IO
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
        c += state.shape[0]
        row[c + 2] = fault
        return fault

    @jit
    def recompute_dac(io, ctrl, safety, adc_codes, t, seq0, buf, dac_out):
        """DAC codes the controller gives for logged ADC codes adc_codes[k] at times t[k]."""
        adc, si, pose, volts, dac, aux = buf
        for k in range(adc_codes.shape[0]):
            for j in range(adc.shape[0]):
                adc[j] = adc_codes[k, j]
            controller_outputs(io, ctrl, safety, adc, si, pose, volts, dac, t[k], seq0 + k)
            for j in range(dac.shape[0]):
                dac_out[k, j] = dac[j]

    @jit
    def run_lockstep(dev, io, ctrl, safety, buf, rate_hz, first_seq, rows):
        """rows.shape[0] cycles at t = seq / rate_hz: the simulated clock, no waiting."""
        for k in range(rows.shape[0]):
            seq = first_seq + k
            control_cycle(dev, io, ctrl, safety, buf, seq / rate_hz, seq, rows[k])

    return SimpleNamespace(controller_outputs=controller_outputs, control_cycle=control_cycle,
                           recompute_dac=recompute_dac, run_lockstep=run_lockstep)


@kernel_jit
def gather_columns(rows, index, columns, first):
    """columns[first + k, c] = rows[k, index[c]] (NaN where index[c] < 0): the
    figure columns of a chunk of rows (the entry module's run_lockstep_columns)."""
    for k in range(rows.shape[0]):
        for c in range(index.shape[0]):
            columns[first + k, c] = rows[k, index[c]] if index[c] >= 0 else math.nan
