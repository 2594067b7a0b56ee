"""The I/O card interface and its backends.  (Importing it points numba's cache at
this state of the source code: hal.kernel_cache.)"""
from hal import kernel_cache

kernel_cache.configure()
