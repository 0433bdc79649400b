"""What the supervisor tells the control loop each cycle, and the supervisor protocol.

The loop (``exort.runtime``) does, every cycle, in this order (DESIGN.md):

    state   = joints.read()
    verdict = supervisor.check(cycle, state)          # monitors -> run state -> action
    ref     = reference.next(dt)                      # or the stop reference when verdict.action is STOP
    tau     = controller.update(...)                  # or the stop / hold law when not CONTROL
    cmd     = supervisor.limit(tau)                   # hard clamp, rate limit, NaN -> torque off
    joints.write(cmd)

``check`` and ``limit`` are real-time safe: no allocation beyond small numpy temporaries, no I/O, never
raise for a bad value.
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
    STOP = "stop"  # decelerate to rest (Ruckig) and hold with gravity compensation (category 2 / pause)
    TORQUE_OFF = "torque_off"  # zero torque with brakes engaged (category 0, category 1 after its decel)


@dataclass(slots=True)
class Verdict:
    """The supervisor's decision for one cycle.

    Attributes:
        action: what to command.
        run_state: the run state machine's state name after this cycle's events.
        cause: the latest event's one-line cause ("" when nothing happened).
    """

    action: Action
    run_state: str
    cause: str = ""


class Supervisor(Protocol):
    """The safety hook of the control loop. See the module docstring for its place in the cycle."""

    def check(self, cycle: int, state: JointState) -> Verdict: ...

    def limit(self, tau: FloatArray) -> JointCommand: ...


class PassThroughSupervisor:
    """No monitors: always CONTROL, and only the actuator peak-torque clamp. For research simulation.

    Args:
        torque_peak: per-joint peak torque [N·m]; the written command is clipped to ±torque_peak.
    """

    def __init__(self, torque_peak: FloatArray) -> None:
        self.torque_peak = np.asarray(torque_peak, dtype=float)
        self._verdict = Verdict(Action.CONTROL, "RUNNING")

    def check(self, cycle: int, state: JointState) -> Verdict:
        return self._verdict

    def limit(self, tau: FloatArray) -> JointCommand:
        return JointCommand(np.clip(tau, -self.torque_peak, self.torque_peak))
