"""maglevd: real-time controller daemon for the 5-DOF repulsive maglev guiding stage."""
__version__ = "0.1.0"
