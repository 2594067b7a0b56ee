"""The physics of the simulated stage.  (Its kernels are cached per state of the
source code: hal.kernel_cache.)"""
from hal import kernel_cache

kernel_cache.configure()
