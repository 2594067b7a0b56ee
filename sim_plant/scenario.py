"""Scenario events applied to the simulated stage at given times.

An event table is a float64 array of rows (t, kind, channel, value), sorted by t.
"""
import numpy as np
from numba import njit

from sim_plant.layout import P_CARD_HANG, P_CARRIER_MASS, P_MASS, P_RDRIFT, P_RDRIFT_T0, P_SENSOR_OFFSET

EV_PAYLOAD = 1            # value: payload mass (kg) from t on
EV_SENSOR_OFFSET = 2      # channel: sensor 0..4, value: calibration offset (m)
EV_RESISTANCE_DRIFT = 3   # channel: coil 0..4, value: relative drift rate (1/s) from t on
EV_CARD_HANG = 4          # value: seconds of wall time the I/O card stops answering (wall-clock runs)

EVENT_KINDS = {
    "payload_step": (EV_PAYLOAD, None),
    "sensor_offset": (EV_SENSOR_OFFSET, 5),
    "resistance_drift": (EV_RESISTANCE_DRIFT, 5),
    "card_hang": (EV_CARD_HANG, None),
}


def event_table(events):
    """Build the table from validated config dicts {t, kind, channel, value}."""
    rows = []
    for ev in events:
        code, _ = EVENT_KINDS[ev["kind"]]
        rows.append((float(ev["t"]), float(code), float(ev.get("channel", 0)), float(ev["value"])))
    rows.sort(key=lambda r: r[0])
    table = np.zeros((max(len(rows), 1), 4))
    if rows:
        table[:] = rows
    else:
        table[0, 0] = np.inf      # a sentinel that never fires
    return table


@njit(cache=True, nogil=True)
def apply_due_events(events, cursor, p, t):
    """Apply every event with time <= t not yet applied; cursor[0] counts them."""
    while cursor[0] < events.shape[0] and events[cursor[0], 0] <= t:
        row = events[cursor[0]]
        kind, ch, value = int(row[1]), int(row[2]), row[3]
        if kind == EV_PAYLOAD:
            p[P_MASS] = p[P_CARRIER_MASS] + value
        elif kind == EV_SENSOR_OFFSET:
            p[P_SENSOR_OFFSET + ch] = value
        elif kind == EV_RESISTANCE_DRIFT:
            p[P_RDRIFT + ch] = value
            p[P_RDRIFT_T0 + ch] = row[0]
        elif kind == EV_CARD_HANG:
            p[P_CARD_HANG] = value
        cursor[0] += 1
