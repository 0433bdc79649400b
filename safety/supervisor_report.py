"""What a safety supervisor reports off the cycle: the run's final report and a live status snapshot.

``SupervisorReport`` is a mixin of ``safety.supervisor.SafetySupervisor``: it reads the supervisor's run state
machine, event log, limiter and verdict, and changes nothing. ``report`` is the ``{"safety": ...}`` block of a
run's summary (``exort.loop.control_loop``); ``status`` is what the control socket and the fault-reset prompt
show (``exort.operator_io``), from any thread, its values possibly one cycle apart. Units: the limiter's thermal
state as a share of its i²t budget. Not real-time: both build dictionaries and lists.
"""

from __future__ import annotations

from collections.abc import Callable

from safety.events import EventLog
from safety.limiter import CommandLimiter
from safety.state import RunStateMachine
from safety.verdict import Verdict


class SupervisorReport:
    """``report`` and ``status`` over the attributes a ``SafetySupervisor`` keeps (see the module docstring)."""

    machine: RunStateMachine
    log: EventLog
    limiter: CommandLimiter
    verdict: Verdict
    cycle: int
    category: int
    estop_input: bool
    persisting: Callable[[], list[str]]  # the causes that refuse a reset now (the supervisor's method)

    def report(self) -> dict[str, object]:
        """``{"safety": ...}``: the final state, latched causes and the whole event log (JSON-ready)."""
        return {"safety": {
            "final_state": str(self.machine.state),
            "latched_causes": list(self.machine.causes),
            "persisting": self.persisting(),
            "events": self.log.dicts(),
        }}

    def status(self) -> dict[str, object]:
        """A JSON-ready snapshot (any thread; values may be one cycle apart)."""
        return {
            "state": str(self.machine.state),
            "cycle": self.cycle,
            "action": self.verdict.action.value,
            "category": self.category,
            "latched_causes": list(self.machine.causes),
            "persisting": self.persisting(),
            "estop_input": self.estop_input,
            "thermal_fraction": [float(x) for x in self.limiter.thermal / self.limiter.budget],
            "events": len(self.log.records),
        }
