"""The I/O card interface and its backends.  (Importing it limits BLAS to one
thread, hal.blas_threads, and points numba's cache at this state of the source
code, hal.kernel_cache.)"""
from hal import blas_threads, kernel_cache

blas_threads.limit()
kernel_cache.configure()
