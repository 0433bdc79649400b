"""safety: limit monitors, watchdogs, the run / e-stop state machine and the command limiter.

Imports hal and numpy only, and runs every control cycle. ``SafetySupervisor`` is the loop's hook; the
stop law it commands is injected (``exort.loop.stop_laws.RuckigStopLaw``).
"""

from safety.events import EventLog, EventRecord
from safety.limiter import CommandLimiter
from safety.limits import JointLimits, LimitSet
from safety.monitors import BackgroundFaults, Monitors, MonitorSettings
from safety.pass_through import PassThroughSupervisor
from safety.reactions import Cause, Reaction
from safety.state import TRANSITIONS, Event, RunState, RunStateMachine, RunTransition
from safety.supervisor import SafetySupervisor, SupervisorConfig
from safety.verdict import Action, StopLaw, Supervisor, Verdict

__all__ = [
    "TRANSITIONS",
    "Action",
    "BackgroundFaults",
    "Cause",
    "CommandLimiter",
    "Event",
    "EventLog",
    "EventRecord",
    "JointLimits",
    "LimitSet",
    "MonitorSettings",
    "Monitors",
    "PassThroughSupervisor",
    "Reaction",
    "RunState",
    "RunStateMachine",
    "RunTransition",
    "SafetySupervisor",
    "StopLaw",
    "Supervisor",
    "SupervisorConfig",
    "Verdict",
]
