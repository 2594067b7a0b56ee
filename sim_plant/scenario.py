"""Scenario events applied to the simulated stage at given times.

An event table is a float64 array of rows (t, kind, channel, value, duration),
sorted by t.  Besides the physical scenarios (payload, offsets, drift) these
inject faults into the simulated sensors, coils, amplifiers and card.
"""
import numpy as np

from hal.kernel_jit import kernel_jit
from sim_plant.layout import (
    P_ADC_GLITCH,
    P_AMP_LIMIT,
    P_AMP_LIMIT_END,
    P_CARD_HANG,
    P_CARRIER_MASS,
    P_COIL_OPEN_END,
    P_MASS,
    P_RDRIFT,
    P_RDRIFT_T0,
    P_SENSOR_FAULT,
    P_SENSOR_FEND,
    P_SENSOR_FVAL,
    P_SENSOR_OFFSET,
)

from sim_plant.events import (  # noqa: F401  (the codes the kernels below dispatch on)
    EV_ADC_GLITCH, EV_AMP_SATURATION, EV_CARD_HANG, EV_COIL_OPEN, EV_NOISE_BURST, EV_PAYLOAD,
    EV_RESISTANCE_DRIFT, EV_SENSOR_DROPOUT, EV_SENSOR_OFFSET, EV_SENSOR_STUCK, EVENT_KINDS,
)


def event_table(events):
    """Build the table from validated config dicts {t, kind, channel, value}."""
    rows = []
    for ev in events:
        code, _ = EVENT_KINDS[ev["kind"]]
        rows.append((float(ev["t"]), float(code), float(ev.get("channel", 0)), float(ev["value"]),
                     float(ev.get("duration", 0.0))))
    rows.sort(key=lambda r: r[0])
    table = np.zeros((max(len(rows), 1), 5))
    if rows:
        table[:] = rows
    else:
        table[0, 0] = np.inf      # a sentinel that never fires
    return table


@kernel_jit
def apply_due_events(events, cursor, p, t):
    """Apply every event with time <= t not yet applied; cursor[0] counts them."""
    while cursor[0] < events.shape[0] and events[cursor[0], 0] <= t:
        row = events[cursor[0]]
        kind, ch, value = int(row[1]), int(row[2]), row[3]
        end = row[0] + row[4] if row[4] > 0.0 else np.inf
        if kind == EV_PAYLOAD:
            p[P_MASS] = p[P_CARRIER_MASS] + value
        elif kind == EV_SENSOR_OFFSET:
            p[P_SENSOR_OFFSET + ch] = value
        elif kind == EV_RESISTANCE_DRIFT:
            p[P_RDRIFT + ch] = value
            p[P_RDRIFT_T0 + ch] = row[0]
        elif kind == EV_CARD_HANG:
            p[P_CARD_HANG] = value
        elif kind == EV_SENSOR_STUCK or kind == EV_SENSOR_DROPOUT or kind == EV_NOISE_BURST:
            p[P_SENSOR_FAULT + ch] = kind - EV_SENSOR_STUCK + 1
            p[P_SENSOR_FVAL + ch] = value
            p[P_SENSOR_FEND + ch] = end
        elif kind == EV_COIL_OPEN:
            p[P_COIL_OPEN_END + ch] = end
        elif kind == EV_AMP_SATURATION:
            p[P_AMP_LIMIT + ch] = value
            p[P_AMP_LIMIT_END + ch] = end
        elif kind == EV_ADC_GLITCH:
            p[P_ADC_GLITCH] = ch
            p[P_ADC_GLITCH + 1] = value
            p[P_ADC_GLITCH + 2] = row[0] + row[4] if row[4] > 0.0 else -1.0   # -1: one sample
        cursor[0] += 1
