"""Offline controller design on the linearised stage (python-control): the
per-DOF loop models, their margins, bandwidth and noise at rest.  Used by
scripts/design_gains.py; nothing here runs in the loop."""
