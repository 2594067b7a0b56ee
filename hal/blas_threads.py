"""One BLAS thread per process.

maglevd's matrices are small (the observers' and designs' 3x3 Riccati
equations, solved by scipy at every start): a BLAS thread pool only costs.
OpenBLAS's pool threads spin for a while after each call, and a lockstep run
starts with one, so in `maglevd sim` and in every campaign run an OpenBLAS
thread sat busy on the other CPU (30 % of a perf profile of the whole process);
two such processes side by side ran at half speed.  The limit must be in the
environment before numpy first loads its BLAS, so every package of the project
sets it on import (hal/__init__.py); it never overrides a value already set.
"""
import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit():
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
