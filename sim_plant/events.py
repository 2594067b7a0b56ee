"""The scenario events the simulated stage knows: name -> (code, channels), where
channels is how many channels the event addresses (None: none).  Data only, so
that validating a config needs no numba (the kernels: sim_plant.scenario)."""
EV_PAYLOAD = 1            # value: payload mass (kg) from t on
EV_SENSOR_OFFSET = 2      # channel: sensor 0..4, value: calibration offset (m)
EV_RESISTANCE_DRIFT = 3   # channel: coil 0..4, value: relative drift rate (1/s) from t on
EV_CARD_HANG = 4          # value: seconds of wall time the I/O card stops answering (wall-clock runs)
EV_SENSOR_STUCK = 5       # channel: sensor; holds its output for `duration`
EV_SENSOR_DROPOUT = 6     # channel: sensor; reads 0 V for `duration`
EV_NOISE_BURST = 7        # channel: sensor; value: extra noise (m rms) for `duration`
EV_COIL_OPEN = 8          # channel: coil; open circuit for `duration` (0: for good)
EV_AMP_SATURATION = 9     # channel: coil; value: the amplifier input it is stuck at (V) for `duration`
EV_ADC_GLITCH = 10        # channel: ADC channel; value: code offset, for `duration` s (at least one sample)

EVENT_KINDS = {
    "payload_step": (EV_PAYLOAD, None),
    "sensor_offset": (EV_SENSOR_OFFSET, 5),
    "resistance_drift": (EV_RESISTANCE_DRIFT, 5),
    "card_hang": (EV_CARD_HANG, None),
    "sensor_stuck": (EV_SENSOR_STUCK, 5),
    "sensor_dropout": (EV_SENSOR_DROPOUT, 5),
    "noise_burst": (EV_NOISE_BURST, 5),
    "coil_open": (EV_COIL_OPEN, 5),
    "amp_saturation": (EV_AMP_SATURATION, 5),
    "adc_glitch": (EV_ADC_GLITCH, 10),
}
