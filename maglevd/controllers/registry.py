"""Controller kernels by `controller.type`."""
from maglevd.controllers import zero_current

CONTROLLERS = {
    "none": zero_current,
}
