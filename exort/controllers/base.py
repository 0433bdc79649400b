"""The controller protocol every control law implements, and the shared configuration loader.

Controllers hold a *nominal* model (``exort.model.RobotModel``), built from the robot config; the plant
may differ from it. They never import a driver.

- ``reset(state, ref)``: clear internal state (integrators, filters, adaptive weights) before a run.
- ``update(t, state, ref, dt) -> tau``: one control step, t and dt in s, tau in N·m, shape (n,).
  Real-time safe: no allocation beyond small numpy temporaries, no I/O, no exceptions for control flow.
- ``diagnostics() -> dict[str, ndarray]``: internal signals of the last step (sliding surfaces s, σ,
  adaptive gains, ...), each of shape (n,), for telemetry and figures. Keys are stable for a controller.
- ``track(applied)``: after each update the loop passes the torque actually written (after the safety
  limiter's torque and torque-rate clamp, N·m). A law whose state integrates its own output (the dynamic
  sliding-mode family's u = ∫u̇) continues from it (anti-windup by tracking); the base's is a no-op, for
  laws without such state. Real-time safe.

Laws subclass ``Controller`` explicitly, so they inherit the default ``track``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState

#: the fastest control rate exort runs [Hz] (``exort.loop.scheduler.MAX_RATE_HZ``): gain bounds that no sampled
#: loop can meet are taken at its period
FASTEST_RATE_HZ = 5000.0


class Controller(Protocol):
    """A joint-torque control law. See the module docstring."""

    name: str

    def reset(self, state: JointState, ref: Reference) -> None: ...

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray: ...

    def diagnostics(self) -> dict[str, FloatArray]: ...

    def track(self, applied: FloatArray) -> None:
        """The torque written after this cycle's update [N·m]; no state to correct by default."""


def per_joint(value: FloatArray | float, n: int) -> FloatArray:
    """``value`` (a scalar or an (n,) vector) as a fresh float64 array of shape (n,)."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


class ModelBased(Controller):
    """What every model-based law holds: its config name, the nominal robot, its Pinocchio model with a
    ``Data`` of the law's own, and the joint count ``n``."""

    def __init__(self, robot: RobotModel, name: str) -> None:
        self.name = name
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n = robot.n
