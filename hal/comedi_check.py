"""What `ComediCard.open()` checks on the card against the config, and the plan the
kernels run from: the subdevices, each channel's chanspec, maxdata and range, and the
software calibration (hal/comedi_card.py).  Every refusal is one line naming the
config key, the channel and what the card offers."""
import ctypes
import os
from collections import namedtuple

import numpy as np

from hal.kernel_jit import kernel_jit
from hal import comedi_lib as cl
from hal.comedi_lib import ComediError


@kernel_jit
def softcal_poly(cal, x):
    """comedi_to_physical / comedi_from_physical: sum c_i (x - origin)^i."""
    d = x - cal[4]
    y = 0.0
    p = 1.0
    for i in range(int(cal[5]) + 1):
        y += cal[i] * p
        p *= d
    return y


Plan = namedtuple("Plan", "ai ao ai_specs ao_specs ai_maxdata ao_maxdata adc_cal dac_cal calibration safe_raw")


def device_paths(settings):
    """[(config key, path)]: the input card, then the output card when it is another one."""
    paths = [("hal.comedi.device", settings["device"])]
    if settings["ao_device"] and settings["ao_device"] != settings["device"]:
        paths.append(("hal.comedi.ao_device", settings["ao_device"]))
    return paths


def open_devices(lib, settings):
    """comedi_t handles of device_paths(settings), in order; ComediError (one line, with
    a hint) for one that cannot be opened, after closing those already open."""
    handles = []
    try:
        for key, path in device_paths(settings):
            handle = lib.comedi_open(path.encode())
            if not handle:
                raise ComediError(f"{key}: cannot open {path}: {lib.error()}" + device_hint(path))
            handles.append(handle)
    except ComediError:
        for h in handles:
            lib.comedi_close(h)
        raise
    return handles


def device_hint(device):
    if not os.path.exists(device):
        return " (no such device: is the driver loaded? `ls /dev/comedi*`, `dmesg | grep -i comedi`)"
    if not os.access(device, os.R_OK | os.W_OK):
        return (" (permission: add the user to the group that owns it, usually `iocard`: "
                "`sudo usermod -aG iocard $USER`, or a udev rule; README \"A Comedi card\")")
    return ""


def _subdevice(lib, handle, configured, kind, what):
    """The configured subdevice index, or the first of its kind (-1)."""
    want = cl.SUBD_AI if kind == "ai" else cl.SUBD_AO
    key = f"hal.comedi.{kind}_subdevice"
    if configured < 0:
        sd = lib.comedi_find_subdevice_by_type(handle, want, 0)
        if sd < 0:
            raise ComediError(f"{key}: the card has no {what} subdevice")
        return sd
    n = lib.comedi_get_n_subdevices(handle)
    if configured >= n:
        raise ComediError(f"{key}: {configured}, but the card has subdevices 0..{n - 1}")
    got = lib.comedi_get_subdevice_type(handle, configured)
    if got != want:
        name = cl.SUBDEVICE_TYPES[got] if 0 <= got < len(cl.SUBDEVICE_TYPES) else str(got)
        raise ComediError(f"{key}: subdevice {configured} is {name}, not {what}")
    return configured


def _range_index(lib, handle, sd, chan, configured, range_v, key):
    """The range of ±range_v volts on the channel: the configured index checked, or found (-1)."""
    n = lib.comedi_get_n_ranges(handle, sd, chan)
    offered = []
    for r in range(max(n, 0)):
        rng = lib.comedi_get_range(handle, sd, chan, r)
        if rng:
            offered.append((r, rng.contents.min, rng.contents.max, rng.contents.unit))
    match = [r for r, lo, hi, unit in offered
             if unit == 0 and abs(lo + range_v) <= 1e-6 * range_v and abs(hi - range_v) <= 1e-6 * range_v]
    text = ", ".join(f"{r}: [{lo:g}, {hi:g}] {cl.UNITS.get(u, u)}" for r, lo, hi, u in offered) or "none"
    if configured >= 0:
        if configured >= len(offered):
            raise ComediError(f"{key}: range {configured} does not exist on channel {chan}; it offers {text}")
        if configured not in match:
            r, lo, hi, u = offered[configured]
            raise ComediError(f"{key}: range {configured} of channel {chan} is [{lo:g}, {hi:g}] "
                              f"{cl.UNITS.get(u, u)}, the config needs [-{range_v:g}, {range_v:g}] V; "
                              f"it offers {text}")
        return configured
    if not match:
        raise ComediError(f"{key}: channel {chan} has no [-{range_v:g}, {range_v:g}] V range; it offers {text}")
    return match[0]


def _softcal(lib, handle, sd, chans, ranges, direction, setting):
    """float64[n, 6] polynomials for the channels (order -1: none), and what was used."""
    cal = np.full((len(chans), 6), -1.0)
    if setting == "none":
        return cal, "none (offset binary)"
    flags = lib.comedi_get_subdevice_flags(handle, sd)
    if flags < 0 or not flags & cl.SDF_SOFT_CALIBRATED:
        return cal, "hardware (offset binary)"
    if lib.comedi_get_default_calibration_path is None or lib.comedi_get_softcal_converter is None:
        return cal, "soft-calibrated card, but this comedilib has no softcal API: uncalibrated"
    path = lib.comedi_get_default_calibration_path(handle)
    parsed = lib.comedi_parse_calibration_file(ctypes.string_at(path)) if path else None
    if not parsed:
        return cal, "soft-calibrated card without a calibration file (run comedi_soft_calibrate): uncalibrated"
    poly = cl.ComediPolynomial()
    try:
        for i, (chan, rng) in enumerate(zip(chans, ranges)):
            if lib.comedi_get_softcal_converter(sd, chan, rng, direction, parsed, poly) < 0:
                raise ComediError(f"hal.comedi: the calibration file has no converter for subdevice {sd} "
                                  f"channel {chan} range {rng}; run comedi_soft_calibrate")
            cal[i, :4] = list(poly.coefficients)
            cal[i, 4] = poly.expansion_origin
            cal[i, 5] = min(int(poly.order), 3)
    finally:
        if lib.comedi_cleanup_calibration is not None:
            lib.comedi_cleanup_calibration(parsed)
    return cal, "software (comedi_get_softcal_converter)"


def check_card(lib, handles, channels, s):
    """Everything the loop needs from the card(s) (handles: the input card's and the
    output card's, the same one twice without hal.comedi.ao_device), checked against
    the config (ComediError naming the key, the channel and what the card offers)."""
    ai = _subdevice(lib, handles[0], s["ai_subdevice"], "ai", "analog input")
    ao = _subdevice(lib, handles[1], s["ao_subdevice"], "ao", "analog output")
    specs, maxdata, used_ranges = {}, {}, {}
    for kind, handle, sd, chans, ranges, arefs, bits, range_v in (
            ("ai", handles[0], ai, s["ai_channels"], s["ai_ranges"], s["ai_arefs"], channels.adc_bits,
             channels.adc_range_v),
            ("ao", handles[1], ao, s["ao_channels"], s["ao_ranges"], s["ao_arefs"], channels.dac_bits,
             channels.dac_range_v)):
        n_chan = lib.comedi_get_n_channels(handle, sd)
        names = channels.adc_names if kind == "ai" else channels.dac_names
        specs[kind], used_ranges[kind] = [], []
        for i, chan in enumerate(chans):
            key = f"hal.comedi.{kind}_channels[{i}] ({names[i]})"
            if chan >= n_chan:
                raise ComediError(f"{key}: channel {chan}, but subdevice {sd} has channels 0..{n_chan - 1}")
            md = lib.comedi_get_maxdata(handle, sd, chan)
            if md != 2 ** bits - 1:
                width = f"{md.bit_length()}-bit (maxdata {md})" if md else "no maxdata"
                conf = "hal.adc_bits" if kind == "ai" else "hal.dac_bits"
                raise ComediError(f"{key}: the card's converter is {width}, {conf} is {bits}")
            maxdata.setdefault(kind, md)
            rng = _range_index(lib, handle, sd, chan, ranges[i], range_v, f"hal.comedi.{kind}_ranges[{i}] ({names[i]})")
            used_ranges[kind].append(rng)
            specs[kind].append(cl.cr_pack(chan, rng, cl.AREFS[arefs[i]]))
    adc_cal, ai_how = _softcal(lib, handles[0], ai, s["ai_channels"], used_ranges["ai"], cl.COMEDI_TO_PHYSICAL,
                               s["calibration"])
    dac_cal, ao_how = _softcal(lib, handles[1], ao, s["ao_channels"], used_ranges["ao"], cl.COMEDI_FROM_PHYSICAL,
                               s["calibration"])
    safe_raw = []
    for k in range(channels.n_dac):
        if dac_cal[k, 5] < 0:
            safe_raw.append(2 ** (channels.dac_bits - 1))
        else:
            safe_raw.append(int(min(max(np.floor(softcal_poly.py_func(dac_cal[k], 0.0) + 0.5), 0), maxdata["ao"])))
    return Plan(ai, ao, specs["ai"], specs["ao"], maxdata["ai"], maxdata["ao"], adc_cal, dac_cal,
                f"inputs: {ai_how}; outputs: {ao_how}", safe_raw)
