"""`controller.type: none` — all amplifier inputs at 0 V (open loop)."""
from hal.kernel_jit import kernel_jit
from maglevd.rt.array_layout import ArrayLayout

GAINS = ArrayLayout([("dt", 1)])
STATE = ArrayLayout([("unused", 1)])


@kernel_jit
def step(t, pose, coil_currents, gains, state, amp_volts):
    for k in range(amp_volts.shape[0]):
        amp_volts[k] = 0.0


def fill_gains(config, gains):
    gains[0] = 1.0 / config["loop"]["rate_hz"]
