"""Fault codes, as status and /maglev/event name them."""
NONE, OVERRUNS, SENSOR_RANGE, SENSOR_STUCK, SENSOR_JUMP, NON_FINITE, COIL_MISMATCH, TRAVEL = range(8)
NAMES = ("", "overruns", "sensor_range", "sensor_stuck", "sensor_jump", "non_finite", "coil_mismatch", "travel")
WHAT = {
    OVERRUNS: "consecutive overruns of the loop",
    SENSOR_RANGE: "a gap sensor reads outside its range (or has no signal)",
    SENSOR_STUCK: "a gap sensor's code has not changed (a live one always shows noise)",
    SENSOR_JUMP: "a gap sensor jumps further per sample than the carrier can move (noise burst, ADC glitch)",
    NON_FINITE: "a reading or the pose is not finite",
    COIL_MISMATCH: "a coil's current monitor disagrees with its command (open coil, amplifier fault)",
    TRAVEL: "the pose is beyond the travel limits",
}
