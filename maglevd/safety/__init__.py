"""Fault detection in the loop (cf. LinuxCNC's estop_latch, opensourceleg's safety):
small checks on the card's readings and the controller's outputs, a latch, and
the safe state (0 V on every amplifier).  checks.py: one job per check;
monitor.py: runs them each sample and latches the first fault."""
