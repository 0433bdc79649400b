"""The simulated exoskeleton (Pinocchio forward dynamics) as a hal driver, registered as ``"sim"``.

Modules: ``plant`` (the dynamics), ``substep`` (its compiled sub-step), ``driver`` (``SimJointInterface``),
``build`` (the plant from a robot's data), ``factory`` (the registry's factory), ``patient`` and ``ft_sensor``
(the simulated patient and its F/T cuff sensor). Importing this package registers the driver and imports
nothing else: ``SimJointInterface`` and ``Plant`` load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hal.registry import register_driver

if TYPE_CHECKING:
    from drivers.sim_backend.driver import SimJointInterface
    from drivers.sim_backend.plant import Plant

__all__ = ["Plant", "SimJointInterface"]

register_driver("sim", "drivers.sim_backend.factory:plan_sim", default_deploy="sim")


def __getattr__(name: str) -> Any:
    if name == "SimJointInterface":
        from drivers.sim_backend.driver import SimJointInterface

        return SimJointInterface
    if name == "Plant":
        from drivers.sim_backend.plant import Plant

        return Plant
    raise AttributeError(f"module 'drivers.sim_backend' has no attribute {name!r}")
