"""Build the simulated plant (``drivers.sim_backend.Plant``) from a ``RobotModel``.

The one place where the robot config's actuator data become plant arguments; every user of the
simulator (scenarios, ``exort run``, the CAN drive emulator) goes through ``make_plant``. Start-up only.
"""

from __future__ import annotations

from drivers.sim_backend.plant import Plant, TimeFunction
from exort.model import RobotModel


def make_plant(
    robot: RobotModel,
    *,
    rate_hz: float = 5000.0,
    joint_torque: TimeFunction | None = None,
    hand_force: TimeFunction | None = None,
    noise_q: float = 0.0,
    noise_dq: float = 0.0,
    encoder_resolution: float | None = None,
    seed: int = 0,
    friction: bool = True,
) -> Plant:
    """A plant with ``robot``'s dynamics, friction (unless ``friction=False``) and peak-torque saturation.

    ``robot`` may be a perturbed copy (``RobotModel.perturbed``) to simulate model error. Units as in
    ``Plant``: N·m, N, rad, rad/s, Hz.
    """
    scale = 1.0 if friction else 0.0
    return Plant(
        robot.model.copy(),
        viscous=robot.viscous_friction * scale,
        coulomb=robot.coulomb_friction * scale,
        torque_limit=robot.torque_peak,
        hand_frame_id=robot.hand_frame_id,
        rate_hz=rate_hz,
        coulomb_velocity=robot.coulomb_velocity,
        joint_torque=joint_torque,
        hand_force=hand_force,
        noise_q=noise_q,
        noise_dq=noise_dq,
        encoder_resolution=encoder_resolution,
        seed=seed,
    )
