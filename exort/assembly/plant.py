"""Build the simulated plant (``drivers.sim_backend.Plant``) from a ``RobotModel``.

The one place where the robot config's actuator data become plant arguments; every user of the
simulator (scenarios, ``exort run``, the CAN drive emulator) goes through ``make_plant``. Start-up only.
"""

from __future__ import annotations

import math
from typing import Any

from drivers.sim_backend.plant import Plant
from exort.model import RobotModel
from hal.config_section import Section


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


def sensor_options(sec: Section) -> dict[str, Any]:
    """The ``make_plant`` sensor keywords of a config section (a scenario's ``sensors``, the simulator
    deploy config's ``plant``): ``noise_q`` [rad] and ``noise_dq`` [rad/s] (σ, >= 0),
    ``encoder_resolution`` [rad] (> 0; 0 or null: no quantisation) and ``seed`` (>= 0). Leaves
    ``sec.done()`` to the caller."""
    enc = sec.take("encoder_resolution", (float, type(None)), None)
    if enc is not None and not (enc >= 0.0 and math.isfinite(enc)):
        raise sec.error("encoder_resolution", f"{enc:g} rad must be > 0 (0 or null: no quantisation)")
    seed = sec.take("seed", int, 0)
    if seed < 0:
        raise sec.error("seed", f"must be >= 0, got {seed}")
    return {
        "noise_q": sec.number("noise_q", 0.0, lo=0.0),
        "noise_dq": sec.number("noise_dq", 0.0, lo=0.0),
        "encoder_resolution": enc or None,
        "seed": seed,
    }
