"""The run state machine: states, events and an explicit transition table.

::

    IDLE --ARM--> ARMING --ARMED--> HOLD --START/RESUME--> RUNNING --PAUSE--> PAUSED --RESUME--> RUNNING
    RUNNING | PAUSED | HOLD | ARMING --STOP--> STOPPING --STOPPED--> HOLD     (category-2 stop)
                                               STOPPING --BRAKED--> SAFE_OFF  (category-1 stop)
    HOLD | ARMING --DISABLE--> SAFE_OFF --ARM--> ARMING
    any state --ESTOP--> ESTOP;  any state but ESTOP --FAULT--> FAULT         (both latched)
    ESTOP | FAULT --RESET--> SAFE_OFF   (only once every latched cause has cleared)

``TRANSITIONS`` is keyed by (state, event), like the CiA-402 state machine is keyed by its transitions;
every pair not in it is refused. Latching: in ESTOP and FAULT only RESET leaves, and the machine refuses
it while ``persisting`` names a cause; a further ESTOP/FAULT adds its cause and stays latched (a FAULT in
ESTOP stays in ESTOP; an ESTOP in FAULT escalates to ESTOP).

Real-time safe: a transition is a dict lookup and the creation of one small ``RunTransition`` record.
"""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass


class RunState(enum.StrEnum):
    """The run states (string-valued, so ``RunState.RUNNING == "RUNNING"``)."""

    IDLE = "IDLE"  # not armed: torque off, brakes engaged
    ARMING = "ARMING"  # brakes released, hold law at the measured pose, start-up checks running
    HOLD = "HOLD"  # gravity-compensated hold at a pose, ready to run
    RUNNING = "RUNNING"  # the controller tracks the session reference
    PAUSED = "PAUSED"  # decelerated and held; resumes to RUNNING
    STOPPING = "STOPPING"  # an operator stop: decelerating (category 2 or 1)
    SAFE_OFF = "SAFE_OFF"  # torque off, brakes engaged, not latched
    ESTOP = "ESTOP"  # e-stop: latched, reaction per config (default category 0)
    FAULT = "FAULT"  # a monitor tripped: latched, reaction per event


class Event(enum.StrEnum):
    """What can happen to the run state machine."""

    ARM = "arm"  # enable the actuators
    ARMED = "armed"  # start-up checks passed (supervisor)
    START = "start"  # begin the session (runtime)
    PAUSE = "pause"  # operator
    RESUME = "resume"  # operator
    STOP = "stop"  # operator, Ctrl-C/SIGTERM, end of session
    STOPPED = "stopped"  # a category-2 stop has come to rest (supervisor)
    BRAKED = "braked"  # a category-1 stop has come to rest and the brakes are on (supervisor)
    DISABLE = "disable"  # torque off with brakes from rest (runtime exit)
    ESTOP = "estop"  # operator, e-stop input, drill
    FAULT = "fault"  # a monitor (supervisor)
    RESET = "reset"  # operator: leave ESTOP / FAULT


S, E = RunState, Event

#: (state, event) -> next state. Every pair that is not a key is refused.
TRANSITIONS: dict[tuple[RunState, Event], RunState] = {
    (S.IDLE, E.ARM): S.ARMING,
    (S.ARMING, E.ARMED): S.HOLD,
    (S.ARMING, E.STOP): S.STOPPING,
    (S.ARMING, E.DISABLE): S.SAFE_OFF,
    (S.HOLD, E.START): S.RUNNING,
    (S.HOLD, E.RESUME): S.RUNNING,
    (S.HOLD, E.STOP): S.STOPPING,
    (S.HOLD, E.DISABLE): S.SAFE_OFF,
    (S.RUNNING, E.PAUSE): S.PAUSED,
    (S.RUNNING, E.STOP): S.STOPPING,
    (S.PAUSED, E.RESUME): S.RUNNING,
    (S.PAUSED, E.STOP): S.STOPPING,
    (S.STOPPING, E.STOPPED): S.HOLD,
    (S.STOPPING, E.BRAKED): S.SAFE_OFF,
    (S.SAFE_OFF, E.ARM): S.ARMING,
    (S.SAFE_OFF, E.RESUME): S.ARMING,
    (S.ESTOP, E.RESET): S.SAFE_OFF,
    (S.FAULT, E.RESET): S.SAFE_OFF,
    **{(s, E.ESTOP): S.ESTOP for s in RunState},
    **{(s, E.FAULT): S.FAULT for s in RunState if s is not S.ESTOP},
    (S.ESTOP, E.FAULT): S.ESTOP,
}

LATCHED = frozenset({RunState.ESTOP, RunState.FAULT})


@dataclass(frozen=True, slots=True)
class RunTransition:
    """The outcome of one event: accepted or refused (with the reason), and the states around it."""

    event: Event
    before: RunState
    after: RunState
    accepted: bool
    reason: str = ""


class RunStateMachine:
    """Holds the run state and the latched causes; applies events by the table.

    Only the control loop's thread calls ``fire`` (operator requests reach it through the supervisor's
    request queue).
    """

    def __init__(self, initial: RunState = RunState.IDLE) -> None:
        self.state = initial
        self.causes: list[str] = []  # latched causes since the last accepted RESET, oldest first

    @property
    def latched(self) -> bool:
        return self.state in LATCHED

    def fire(self, event: Event, cause: str = "", persisting: tuple[str, ...] = ()) -> RunTransition:
        """Apply ``event``; ``cause`` is recorded for ESTOP/FAULT; ``persisting`` lists the causes that
        are still present (consulted for RESET only)."""
        before = self.state
        after = TRANSITIONS.get((before, event))
        if after is None:
            return RunTransition(event, before, before, False, f"{event.value} is not allowed in {before.value}")
        if event is Event.RESET and persisting:
            return RunTransition(event, before, before, False, "cause persists: " + "; ".join(persisting))
        if event is Event.ESTOP or event is Event.FAULT:
            self.causes.append(cause or event.value)
        elif event is Event.RESET:
            self.causes.clear()
        self.state = after
        return RunTransition(event, before, after, True)


class Request:
    """An operator request waiting for the loop. ``wait`` returns the RunTransition (None on timeout)."""

    __slots__ = ("_done", "cause", "event", "result", "source")

    def __init__(self, event: Event, source: str, cause: str) -> None:
        self.event = event
        self.source = source
        self.cause = cause
        self.result: RunTransition | None = None
        self._done = threading.Event()

    def wait(self, timeout: float) -> RunTransition | None:
        self._done.wait(timeout)
        return self.result

    def finish(self, result: RunTransition) -> None:
        self.result = result
        self._done.set()
