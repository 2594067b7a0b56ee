"""maglevd: real-time controller daemon for the 5-DOF repulsive maglev guiding stage."""
from hal import kernel_cache

__version__ = "0.1.0"

kernel_cache.configure()        # numba's cache, per state of the source code, before any kernel is defined
