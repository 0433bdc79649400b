"""The simulated exoskeleton (Pinocchio forward dynamics) as a hal driver."""

from drivers.sim_backend.driver import SimJointInterface
from drivers.sim_backend.plant import Plant

__all__ = ["Plant", "SimJointInterface"]
