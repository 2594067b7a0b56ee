"""Fault codes, as status and /maglev/event name them, and their one description."""
NONE, OVERRUNS, SENSOR_RANGE, SENSOR_STUCK, SENSOR_JUMP, NON_FINITE, COIL_MISMATCH, TRAVEL, CARD_IO = range(9)
NAMES = ("", "overruns", "sensor_range", "sensor_stuck", "sensor_jump", "non_finite", "coil_mismatch", "travel",
         "card_io")
WHAT = {
    OVERRUNS: "consecutive overruns of the loop",
    SENSOR_RANGE: "a gap sensor reads outside its range (or has no signal)",
    SENSOR_STUCK: "a gap sensor's code has not changed (a live one always shows noise)",
    SENSOR_JUMP: "a gap sensor jumps further per sample than the carrier can move (noise burst, ADC glitch)",
    NON_FINITE: "a reading or the pose is not finite",
    COIL_MISMATCH: "a coil's current monitor disagrees with its command (open coil, amplifier fault)",
    TRAVEL: "the pose is beyond the travel limits",
    CARD_IO: "the I/O card's driver refused a cycle's reads or writes (channel: the driver's errno); "
             "latched even with the safety checks off",
}


def describe(safety_state):
    """The latched fault of a safety monitor's state (maglevd.safety.monitor) as
    status, the logger and `maglevd sim` report it: {cause, what, channel,
    sample}, or None when nothing is latched."""
    from maglevd.safety.monitor import S_CHANNEL, S_LATCH, S_SAMPLE
    code = int(safety_state[S_LATCH])
    if code == NONE:
        return None
    return {"cause": NAMES[code], "what": WHAT.get(code, ""), "channel": int(safety_state[S_CHANNEL]),
            "sample": int(safety_state[S_SAMPLE])}
