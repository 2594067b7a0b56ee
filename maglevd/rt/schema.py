"""The loop's config sections: ``loop:`` (rate) and ``kinematics:`` (the pose estimate's sensor geometry)."""
from maglevd.config.param import Param, _pos

SECTIONS = {
    "loop": {
        "rate_hz": Param(20000.0, "float", "Hz", "control loop rate", gt=0.0, max=100000.0),
    },
    "kinematics": {
        "sensor_as": _pos(0.070, "m", "sensor x position the pose estimate assumes (paper 001 eq. 11)"),
        "sensor_bs": _pos(0.060, "m", "sensor y position the pose estimate assumes"),
    },
}
