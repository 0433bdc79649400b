"""Build the simulated plant (``drivers.sim_backend.Plant``) from a ``RobotModel``.

The one place where the robot config's actuator data become plant arguments; every user of the
simulator (scenarios, ``exort run``, the CAN drive emulator) goes through ``make_plant``. Start-up only.
"""

from __future__ import annotations

from typing import Any

from drivers.sim_backend.plant import Plant
from exort.model import RobotModel


def make_plant(robot: RobotModel, *, friction: bool = True, **options: Any) -> Plant:
    """A plant with ``robot``'s dynamics, friction (unless ``friction=False``) and peak-torque saturation.

    ``robot`` may be a perturbed copy (``RobotModel.perturbed``) to simulate model error. ``options`` are
    the remaining ``Plant`` keywords (``rate_hz``, ``joint_torque``, ``hand_force``, ``noise_q``,
    ``noise_dq``, ``encoder_resolution``, ``seed``), with ``Plant``'s units and defaults.
    """
    scale = 1.0 if friction else 0.0
    return Plant(
        robot.model.copy(),
        viscous=robot.viscous_friction * scale,
        coulomb=robot.coulomb_friction * scale,
        torque_limit=robot.torque_peak,
        hand_frame_id=robot.hand_frame_id,
        coulomb_velocity=robot.coulomb_velocity,
        **options,
    )
