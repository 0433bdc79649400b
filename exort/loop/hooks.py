"""What the control loop is handed besides joints, controller, reference and supervisor: its hooks.

- ``Watched``: a background worker whose stored exception the loop reads every cycle;
- ``CycleSampler``: takes each cycle's telemetry in place of the ring row (research runs);
- ``InteractionObserver``: the sensorless interaction-torque estimate;
- ``Drill``: fault-injection hooks.

Each is called from ``ControlLoop.step`` and keeps its real-time rules: no I/O, no blocking, nothing kept of
the arrays it is given beyond the call. Units as the loop's: s, rad, rad/s, N·m.
"""

from __future__ import annotations

from typing import Protocol

from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState
from safety.verdict import Supervisor


class Watched(Protocol):
    """A background worker whose stored exception the loop checks every cycle (it only reads it)."""

    @property
    def error(self) -> BaseException | None: ...


class CycleSampler(Protocol):
    """Takes each cycle's telemetry in place of the ring row (a research run's traces). Real-time rules as
    ``ControlLoop.step``; it must not keep the arrays it is given (the reference may be rewritten in place).

    ``start`` gets the controller's diagnostics after its reset (their keys and sizes), once, before the first
    cycle. ``written`` is the command written [N·m] (zeros with the brakes on); ``diagnostics`` the
    controller's in a CONTROL cycle, else None.
    """

    def start(self, diagnostics: dict[str, FloatArray]) -> None: ...

    def sample(self, cycle: int, t: float, state: JointState, ref: Reference, written: FloatArray,
               diagnostics: dict[str, FloatArray] | None) -> None: ...


class InteractionObserver(Protocol):
    """The interaction-torque estimate (``exort.interaction.momentum_observer.MomentumObserver``) [N·m]."""

    def reset(self, q: FloatArray, dq: FloatArray) -> None: ...

    def update(self, q: FloatArray, dq: FloatArray, tau_applied: FloatArray, dt: float) -> FloatArray: ...


class Drill(Protocol):
    """Fault-injection hooks (``exort.operator_io.drills.FaultDrill``); each is called once per cycle."""

    def tick(self, cycle: int, t: float, supervisor: Supervisor) -> None: ...

    def sensor(self, state: JointState) -> JointState: ...

    def late(self) -> bool: ...
