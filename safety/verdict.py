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
    supervisor.written(joints.write(cmd))                   # a failed write is a fault

A fault found by ``check`` or by ``limit`` changes the action in the same cycle; one found by ``written``
in the next. Implementations: ``safety.supervisor.SafetySupervisor`` and ``safety.pass_through``.
The cycle's methods are real-time safe: no allocation beyond small numpy temporaries (and small records
on a fault), no I/O, never raise for a bad value.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.monitors import BackgroundFaults
from safety.state import Event, RunState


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
    """The safety hook of the control loop: everything the loop asks of it (see the module docstring).

    In the cycle (loop thread, real-time safe): ``check``, ``limit``, ``controller_failed``, ``written``, the
    properties. Run control: ``fire`` (loop thread), ``request`` (any thread), ``complete`` (the reference
    has ended), ``finish`` (after the last cycle), ``report`` (off the cycle).
    """

    @property
    def state(self) -> RunState:
        """The run state."""
        ...

    @property
    def settled(self) -> bool:
        """Nothing is decelerating (the run may end once an exit is requested)."""
        ...

    @property
    def ended(self) -> bool:
        """The supervisor has ended the run: the loop stops before the next cycle."""
        ...

    @property
    def stop_pose(self) -> FloatArray:
        """The pose a stop holds [rad] (the telemetry's q_d while not in CONTROL)."""
        ...

    @property
    def torque_limit(self) -> FloatArray:
        """The per-joint torque clamp in force [N·m]."""
        ...

    @property
    def background(self) -> BackgroundFaults:
        """Where the loop stores a watched worker's exception (a fault at the next ``check``)."""
        ...

    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict: ...

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand: ...

    def controller_failed(self, exc: BaseException) -> None: ...

    def written(self, status: WriteStatus) -> None:
        """What ``joints.write`` returned for this cycle's command."""
        ...

    def fire(self, event: Event, source: str = "runtime", cause: str = "") -> object: ...

    def request(self, event: Event, source: str = "operator", cause: str = "") -> object: ...

    def complete(self) -> None:
        """The reference has nothing more to do."""
        ...

    def finish(self, completed: bool, cause: str) -> str:
        """After the last cycle: leave the actuators safe, and say how the run ended (``completed``: the
        reference ended; ``cause``: why the loop asked to stop, "" if it did not)."""
        ...

    def report(self) -> dict[str, object]:
        """Entries for the run summary (JSON-ready; may be empty)."""
        ...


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
    - ``stop_pose``: the pose the stop holds [rad].
    """

    stop_pose: FloatArray

    def begin(self, state: JointState, category: int) -> None: ...

    def escalate(self, category: int) -> None: ...

    def update(self, state: JointState) -> FloatArray: ...

    @property
    def settled(self) -> bool: ...

    @property
    def braking(self) -> bool: ...
