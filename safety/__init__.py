"""safety: limit monitors, watchdogs, the run / e-stop state machine and the command limiter.

Imports hal and numpy only, and runs every control cycle.
"""

from safety.verdict import Action, PassThroughSupervisor, Supervisor, Verdict

__all__ = ["Action", "PassThroughSupervisor", "Supervisor", "Verdict"]
