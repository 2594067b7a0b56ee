"""What a Comedi card offers, the way comedilib's `comedi_board_info` shows it, and
whether it matches the config (hal.comedi_check.check_card)."""
from hal import comedi_lib as cl
from hal.comedi_check import check_card, device_paths, open_devices
from hal.comedi_lib import ComediError


def rated_samples_per_s(lib, handle, subdevice, n_channels):
    """The subdevice's fastest aggregate conversion rate from comedi_get_cmd_generic_timed
    (convert_arg: ns per conversion), or None where the driver has no timed command."""
    if lib.comedi_get_cmd_generic_timed is None:
        return None
    cmd = cl.ComediCmd()
    if lib.comedi_get_cmd_generic_timed(handle, subdevice, cmd, n_channels, 0) < 0 or cmd.convert_arg == 0:
        return None
    return 1e9 / cmd.convert_arg


def _ranges(lib, handle, sd, chan):
    out = []
    for r in range(max(lib.comedi_get_n_ranges(handle, sd, chan), 0)):
        rng = lib.comedi_get_range(handle, sd, chan, r)
        if rng:
            out.append((rng.contents.min, rng.contents.max, cl.UNITS.get(rng.contents.unit, str(rng.contents.unit))))
    return out


def _describe(lib, handle, path, n_adc):
    info = {"device": path, "driver": (lib.comedi_get_driver_name(handle) or b"").decode(),
            "board": (lib.comedi_get_board_name(handle) or b"").decode(), "subdevices": []}
    for sd in range(lib.comedi_get_n_subdevices(handle)):
        kind = lib.comedi_get_subdevice_type(handle, sd)
        entry = {"index": sd, "type": cl.SUBDEVICE_TYPES[kind] if 0 <= kind < len(cl.SUBDEVICE_TYPES) else str(kind)}
        if kind != 0:
            flags = lib.comedi_get_subdevice_flags(handle, sd)
            entry.update(channels=lib.comedi_get_n_channels(handle, sd), maxdata=lib.comedi_get_maxdata(handle, sd, 0),
                         ranges=_ranges(lib, handle, sd, 0),
                         soft_calibrated=bool(flags >= 0 and flags & cl.SDF_SOFT_CALIBRATED))
            if kind == cl.SUBD_AI:
                entry["rated_samples_per_s"] = rated_samples_per_s(lib, handle, sd, n_adc)
        info["subdevices"].append(entry)
    return info


def probe(settings, channels):
    """{library, cards: [{device, driver, board, subdevices}], match, ok} for the
    configured card (and hal.comedi.ao_device); ComediError when the library or a
    device cannot be opened."""
    lib = cl.Comedilib(settings["library"])
    paths = device_paths(settings)
    handles = open_devices(lib, settings)
    try:
        info = {"library": lib.name, "cards": [_describe(lib, h, p, channels.n_adc) for h, (_, p) in zip(handles, paths)]}
        try:
            plan = check_card(lib, (handles[0], handles[-1]), channels, settings)
            where = f"inputs on subdevice {plan.ai}, outputs on subdevice {plan.ao}"
            if len(handles) == 2:
                where += f" of {paths[1][1]}"
            info["match"] = f"ok: {where}; calibration {plan.calibration}"
            info["ok"] = True
        except ComediError as e:
            info["match"] = f"NO: {e}"
            info["ok"] = False
        return info
    finally:
        for h in handles:
            lib.comedi_close(h)


def format_probe(info):
    """comedi_board_info's layout, then the config check."""
    lines = []
    for card in info["cards"]:
        lines += _format_card(card, info["library"])
    lines.append(f"matches the config: {info['match']}")
    return "\n".join(lines)


def _format_card(info, library):
    lines = ["overall info:", f"  device: {info['device']}  (library {library})",
             f"  driver name: {info['driver']}", f"  board name: {info['board']}",
             f"  number of subdevices: {len(info['subdevices'])}"]
    for s in info["subdevices"]:
        lines.append(f"subdevice {s['index']}:")
        lines.append(f"  type: {s['type']}")
        if "channels" not in s:
            continue
        lines.append(f"  number of channels: {s['channels']}")
        lines.append(f"  max data value: {s['maxdata']}  ({s['maxdata'].bit_length()}-bit)")
        lines.append("  ranges (channel 0): " + " ".join(f"[{lo:g},{hi:g}]{' ' + u if u else ''}"
                                                     for lo, hi, u in s["ranges"]))
        if s["soft_calibrated"]:
            lines.append("  software calibrated (comedi_soft_calibrate)")
        if "rated_samples_per_s" in s:
            r = s["rated_samples_per_s"]
            lines.append(f"  rated aggregate speed: {r / 1e3:,.0f} kS/s" if r else
                         "  rated aggregate speed: unknown (no timed command)")
    return lines
