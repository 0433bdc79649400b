"""exort: a real-time control runtime for a 5-DOF upper-limb rehabilitation exoskeleton."""

__version__ = "0.1.0"
