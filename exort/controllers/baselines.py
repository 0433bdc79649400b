"""Baseline controllers that practitioners would use instead of sliding mode.

- ``PDGravity``: τ = g(q) − K_p e − K_d ė, with e = q − q_d. Globally stable for set-points (Takegaki &
  Arimoto 1981); on a moving reference it leaves a bounded error of order M q̈_d / K_p.
- ``ComputedTorque``: τ = M(q) (q̈_d − K_d ė − K_p e) + C(q, q̇) q̇ + g(q) [+ friction(q̇)]. With an exact
  model the error obeys ë + K_d ė + K_p e = 0 and decays exponentially.

Both use the nominal model; gains per joint (N·m/rad, N·m·s/rad for PD+g; 1/s², 1/s for computed torque).
``update`` is real-time safe: one Pinocchio pass (RNEA) and a few small numpy operations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.controllers.base import Controller
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState


def _gains(robot: RobotModel, params: Section) -> tuple[FloatArray, FloatArray]:
    """``kp`` (every entry > 0) and ``kd`` (>= 0): a zero or negative stiffness, or a negative damping, is
    refused (as ``SlidingMode.from_config`` refuses negative gains), not left to the overspeed monitor."""
    kp, kd = params.vector("kp", robot.n), params.vector("kd", robot.n)
    params.require("kp", kp, 0.0, strict=True, joints=robot.joint_names)
    params.require("kd", kd, 0.0, joints=robot.joint_names)
    return kp, kd


class _JointSpacePD(Controller):
    """Shared state of the two baselines: nominal model, gains and the last error."""

    def __init__(self, robot: RobotModel, kp: FloatArray, kd: FloatArray, name: str) -> None:
        self.name = name
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self._e = np.zeros(robot.n)

    def reset(self, state: JointState, ref: Reference) -> None:
        self._e = state.q - ref.q

    def diagnostics(self) -> dict[str, FloatArray]:
        return {"e": self._e}


class PDGravity(_JointSpacePD):
    """PD plus gravity compensation. See the module docstring."""

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        e = state.q - ref.q
        self._e = e
        g = pin.computeGeneralizedGravity(self.model, self.data, state.q)
        return np.asarray(g - self.kp * e - self.kd * (state.dq - ref.dq))

    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> PDGravity:
        ctl = cls(robot, *_gains(robot, params), name)
        params.done()
        return ctl


class ComputedTorque(_JointSpacePD):
    """Computed-torque (inverse dynamics) PD. See the module docstring."""

    def __init__(self, robot: RobotModel, kp: FloatArray, kd: FloatArray, name: str, friction: bool) -> None:
        super().__init__(robot, kp, kd, name)
        self.friction = friction

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        e = state.q - ref.q
        self._e = e
        a = ref.ddq - self.kd * (state.dq - ref.dq) - self.kp * e
        tau = np.asarray(pin.rnea(self.model, self.data, state.q, state.dq, a))
        if self.friction:
            tau = tau + self.robot.friction(state.dq)
        return tau

    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> ComputedTorque:
        ctl = cls(robot, *_gains(robot, params), name, params.take("friction_compensation", bool, True))
        params.done()
        return ctl
