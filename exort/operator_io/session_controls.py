"""What the operator inputs (keys, the ``exort ctl`` socket) may do to a running session.

``SessionControls`` is the part of the safety supervisor they use: queue a run-state event (``request``,
applied by the loop at its next cycle), read the run state and a status snapshot, and store their own
failure as a background fault. ``safety.supervisor.SafetySupervisor`` has it, and so has
``exort.operator_io.fault_reset.FaultResetInputs``, which fault-resets the actuators before a RESET.
Any thread; never called from the control cycle.
"""

from __future__ import annotations

from typing import Protocol

from safety.monitors import BackgroundFaults
from safety.state import Event, Request, RunState


class SessionControls(Protocol):
    """The supervisor as the operator inputs see it."""

    @property
    def state(self) -> RunState: ...

    @property
    def background(self) -> BackgroundFaults: ...

    def request(self, event: Event | str, source: str = "operator", cause: str = "") -> Request: ...

    def status(self) -> dict[str, object]: ...
