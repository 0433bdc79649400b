"""Build the simulated plant (``Plant``) from a robot's dynamics and actuator data.

The one place where the robot config's actuator data become plant arguments; every user of the
simulator (scenarios, ``exort run``'s ``sim`` driver, the CAN drive emulator) goes through ``make_plant``.
The robot is anything with the attributes of ``PlantRobot`` (``exort.model.RobotModel`` has them), so
this package needs nothing of exort. Units: rad, rad/s, N·m, N·m·s/rad, Hz. Start-up only.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import pinocchio as pin

from drivers.sim_backend.plant import Plant
from hal.config_section import Section
from hal.types import FloatArray


@runtime_checkable
class PlantRobot(Protocol):
    """The robot data a plant is built from, in the robot's joint order."""

    @property
    def model(self) -> pin.Model: ...  # the Pinocchio model (armature in ``model.armature``)
    @property
    def viscous_friction(self) -> FloatArray: ...  # [N·m·s/rad]
    @property
    def coulomb_friction(self) -> FloatArray: ...  # [N·m]
    @property
    def coulomb_velocity(self) -> float: ...  # v_c of the smoothed Coulomb term [rad/s]
    @property
    def torque_peak(self) -> FloatArray: ...  # actuator saturation [N·m]
    @property
    def hand_frame_id(self) -> int: ...  # where a hand force acts


#: upper bounds of the plant's keys: an integration rate the CPU can hold, noise a sensor could have
MAX_PLANT_RATE_HZ = 100_000.0
MAX_NOISE_Q = 1.0  # rad (σ)
MAX_NOISE_DQ = 10.0  # rad/s (σ)

def make_plant(robot: PlantRobot, *, friction: bool = True, **options: Any) -> Plant:
    """A plant with ``robot``'s dynamics, friction (unless ``friction=False``) and peak-torque saturation.

    ``robot`` may be a perturbed copy (``RobotModel.perturbed``) to simulate model error. ``options`` are
    the remaining ``Plant`` keywords (``rate_hz``, ``joint_torque``, ``hand_force``, ``noise_q``,
    ``noise_dq``, ``encoder_resolution``, ``seed``, ``actuation_delay``), with ``Plant``'s units and defaults.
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
        "noise_q": sec.number("noise_q", 0.0, lo=0.0, hi=MAX_NOISE_Q),
        "noise_dq": sec.number("noise_dq", 0.0, lo=0.0, hi=MAX_NOISE_DQ),
        "encoder_resolution": enc or None,
        "seed": seed,
    }


def plant_options(sec: Section, *, min_rate_hz: float) -> dict[str, Any]:
    """The ``make_plant`` keywords of the simulator deploy config's ``plant`` section (``sim.yaml``):
    ``rate_hz`` (at least the control rate ``min_rate_hz``) and the sensor keys (``sensor_options``).
    Leaves ``sec.done()`` to the caller."""
    return {"rate_hz": sec.number("rate_hz", 5000.0, lo=min_rate_hz, hi=MAX_PLANT_RATE_HZ), **sensor_options(sec)}
