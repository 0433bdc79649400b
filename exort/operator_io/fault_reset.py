"""An operator's reset that first fault-resets the actuators (``JointInterface.reset_faults``).

``FaultResetInputs`` is the supervisor as the operator inputs (keys, ``exort ctl``) see it: a RESET first
asks the actuators in a fault for a fault reset (on CiA-402 drives a rising edge of controlword bit 7 with
the next cyclic writes; the power stage stays off, brakes engaged) and waits, for at most ``cycles``
control cycles (and ``max_wait_s``), for every actuator to leave its fault, then queues the supervisor's
RESET, which the supervisor refuses, naming the cause, while one still reports a fault. Joints with
nothing to reset (``reset_faults()`` is 0: the simulator) pass the RESET on at once. Every other request,
the state, the status and the background faults are the supervisor's (``SessionControls``). Called
from the input threads, never from the control loop's (it sleeps).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hal.interface import JointInterface
from safety.state import Event

if TYPE_CHECKING:
    from safety.monitors import BackgroundFaults
    from safety.state import Request, RunState
    from safety.supervisor import SafetySupervisor


@dataclass(frozen=True)
class FaultResetInputs:
    """The supervisor's request API with a fault reset of ``joints`` before each RESET.

    Attributes:
        supervisor: the session's supervisor.
        joints: the session's joints.
        cycle: the control cycles run so far (read from the input thread; the loop's ``cycle``).
        period_s: the control period [s]: the actuators' state changes only at a ``read()``, so it is
            looked at once a period.
        cycles: the most control cycles to wait for the actuators to leave their fault.
        max_wait_s: the most seconds to wait.
    """

    supervisor: SafetySupervisor
    joints: JointInterface
    cycle: Callable[[], int]
    period_s: float
    cycles: int = 20
    max_wait_s: float = 10.0

    def request(self, event: Event | str, source: str = "operator", cause: str = "") -> Request:
        joints = self.joints
        if Event(event) is Event.RESET and joints.reset_faults():
            first = self.cycle()
            deadline = time.monotonic() + self.max_wait_s
            while joints.faulted and self.cycle() - first < self.cycles and time.monotonic() < deadline:
                # a 5 ms poll took most of the one emulated CPU of the test VM, and the TPDOs came late for it
                time.sleep(self.period_s)
        return self.supervisor.request(event, source, cause)

    @property
    def state(self) -> RunState:
        return self.supervisor.state

    @property
    def background(self) -> BackgroundFaults:
        return self.supervisor.background

    def status(self) -> dict[str, object]:
        return self.supervisor.status()
