"""What the supervisor tells the control loop each cycle, the supervisor protocol, and the stop-law protocol.

The loop (``exort.loop.control_loop``) does, every cycle, in this order (DESIGN.md):

    state   = joints.read()
    verdict = supervisor.check(cycle, state, overrun=late)  # monitors -> run state -> action
    if verdict.action is Action.CONTROL:
        ref = reference.next(dt)
        tau = controller.update(t, state, ref, dt)           # on an exception: supervisor.controller_failed(exc)
        cmd = supervisor.limit(tau, ref.q)                   # command monitors, then the hard clamp
    else:
        cmd = supervisor.limit(None)                         # the supervisor's stop / hold law, clamped
    joints.write(cmd)

A fault found by ``check`` or by ``limit`` changes the action in the same cycle, so the reaction's
command is the one written in the cycle that detected the fault.

``check`` and ``limit`` are real-time safe: no allocation beyond small numpy temporaries (and small
records on a fault), no I/O, never raise for a bad value.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hal.types import FloatArray, JointCommand, JointState


class Action(enum.Enum):
    """What the loop does with the actuators this cycle."""

    CONTROL = "control"  # the controller tracks the session reference
    STOP = "stop"  # the supervisor's stop law: decelerate (Ruckig) and hold with gravity compensation
    TORQUE_OFF = "torque_off"  # zero torque with brakes engaged (category 0, category 1 after its decel)


@dataclass(slots=True)
class Verdict:
    """The supervisor's decision for one cycle (one object, updated in place every cycle).

    Attributes:
        action: what to command.
        run_state: the run state after this cycle's events (a ``safety.state.RunState``, which is a str).
        cause: the latest fault's cause ("" when none since the last reset).
        entered: True in the cycle the run state changed (the runtime re-plans its reference on RUNNING).
        category: the active stop category (0, 1, 2), or -1 when not stopping.
    """

    action: Action
    run_state: str
    cause: str = ""
    entered: bool = False
    category: int = -1


class Supervisor(Protocol):
    """The safety hook of the control loop. See the module docstring for its place in the cycle."""

    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict: ...

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand: ...

    def controller_failed(self, exc: BaseException) -> None: ...


class StopLaw(Protocol):
    """The torque law the supervisor commands when it has taken over from the controller.

    Implemented in ``exort.loop.stop_laws`` (it needs Ruckig and the robot model); injected into the supervisor,
    so ``safety`` itself imports neither.

    - ``begin(state, category)``: start a stop from the measured state. Category 2: decelerate to rest,
      then hold the stop pose with gravity compensation. Category 1: the same deceleration, then
      ``braking``. Category 0: ``braking`` at once.
    - ``escalate(category)``: make the running stop more severe (never less).
    - ``update(state) -> tau``: the torque [N·m] for this cycle. Real-time safe.
    - ``settled``: the deceleration has finished (the arm is held, or braked).
    - ``braking``: the command must be torque off with the brakes engaged.
    """

    def begin(self, state: JointState, category: int) -> None: ...

    def escalate(self, category: int) -> None: ...

    def update(self, state: JointState) -> FloatArray: ...

    @property
    def settled(self) -> bool: ...

    @property
    def braking(self) -> bool: ...


class PassThroughSupervisor:
    """No monitors: always CONTROL, and only the actuator peak-torque clamp. For research simulation.

    A missing or non-finite torque becomes torque off with the brakes engaged (as ``JointInterface.write``
    would do anyway).

    Args:
        torque_peak: per-joint peak torque [N·m]; the written command is clipped to ±torque_peak.
    """

    def __init__(self, torque_peak: FloatArray) -> None:
        self.torque_peak = np.asarray(torque_peak, dtype=float)
        self._neg_peak = -self.torque_peak
        self._verdict = Verdict(Action.CONTROL, "RUNNING")
        self._off = JointCommand.torque_off(len(self.torque_peak))

    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        return self._verdict

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        if tau is None or not np.isfinite(tau).all():
            return self._off
        return JointCommand(np.minimum(np.maximum(tau, self._neg_peak), self.torque_peak))  # = np.clip, cheaper

    def controller_failed(self, exc: BaseException) -> None:
        """Pass-through: the next ``limit(None)`` writes torque off."""
