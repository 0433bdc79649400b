"""The time the CAN master and the drive emulator run on: the host's monotonic clock, or a simulated one.

``HOST_TIME`` is ``time.monotonic()`` [s] and ``time.sleep``: what the master uses on a real bus.
``SimulatedTime`` is one clock that the master and the emulated drives share in lockstep tests: time
passes only when someone sleeps or waits on it (``sleep``, ``advance``), and every party joined to it
(the emulator's timers, the master's heartbeat keeper) runs at the simulated instant it is due, in
order. A test on it therefore gives the same frames and the same timing, in cycles and in simulated
seconds, however slow or loaded the machine is. Parties run on the thread that advances the clock;
the clock holds no lock of its own, so a test advances it from one thread only.
Real-time rules: ``now()`` is one attribute read or one clock call; nothing here allocates per call
except the simulated clock's ordering of its parties while it advances (not on a real bus).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol


class TimeBase(Protocol):
    """A clock in seconds and a way to let time pass on it."""

    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class Party(Protocol):
    """Something that runs on a simulated clock: ``due()`` is when it next has work [s] (inf: none)."""

    def due(self) -> float: ...

    def run(self) -> None: ...


class HostTime:
    """The host's monotonic clock."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0:
            time.sleep(seconds)


HOST_TIME = HostTime()


class SimulatedTime:
    """A clock that only moves when advanced; its parties run at their due instants.

    Args:
        start: the clock's first reading [s] (not 0, so that "never" stays distinguishable from a time).
    """

    def __init__(self, start: float = 1000.0) -> None:
        self.t = start
        self.parties: list[Party] = []

    def now(self) -> float:
        return self.t

    def join(self, party: Party) -> None:
        if party not in self.parties:
            self.parties.append(party)

    def leave(self, party: Party) -> None:
        if party in self.parties:
            self.parties.remove(party)

    def sleep(self, seconds: float) -> None:
        self.advance(max(0.0, seconds))

    def advance(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Move the clock forward by ``seconds``, running each party at every instant it is due on the way;
        stop early at the first instant after which ``until()`` holds. Returns whether it stopped early.
        A party still due at the instant it just ran at waits for the clock to move on."""
        end = self.t + seconds
        ran_at: dict[int, float] = {}
        while True:
            t_next = math.inf
            for p in self.parties:
                due = p.due()
                if due <= self.t and ran_at.get(id(p)) == self.t:
                    continue  # ran at this instant already
                t_next = min(t_next, max(due, self.t))
            if t_next > end:
                break
            self.t = t_next
            for p in list(self.parties):
                if p.due() <= self.t and ran_at.get(id(p)) != self.t:
                    ran_at[id(p)] = self.t
                    p.run()
            if until is not None and until():
                return True
        self.t = max(self.t, end)
        return until is not None and until()
