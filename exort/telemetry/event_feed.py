"""Safety events for the Rerun ``log/events`` entity: from the live event log or its JSON lines.

The safety supervisor's event log (``safety.events.EventLog``) appends records in the control cycle;
``EventFeed`` reads the new ones from the telemetry feed thread in the loop's process (list reads, no lock,
nothing in the cycle), which sends them to the writer process, and
turns them into ``EventLine``s: a cycle number, a TextLog level and the record's one-line message. Replay
reads the same objects from the session's ``events.jsonl`` with ``from_json``.

Levels: a fault is ERROR (an e-stop CRITICAL), a warning or a refused request WARN, a transition INFO.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol


@dataclass(frozen=True, slots=True)
class EventLine:
    """One line of ``log/events``: at control cycle ``cycle``, with a TextLog ``level``."""

    cycle: int
    level: str
    text: str


class EventRecordLike(Protocol):
    """What ``EventFeed`` reads of a ``safety.events.EventRecord``."""

    kind: str
    cycle: int
    cause: str

    def message(self, joint_names: list[str]) -> str: ...


class EventSource(Protocol):
    """An append-only list of event records and the joint names their messages use."""

    records: list[Any]
    joint_names: list[str]


def level_of(kind: str, cause: str) -> str:
    """The TextLog level of a safety record kind (and cause)."""
    if kind == "fault":
        return "CRITICAL" if cause == "estop" else "ERROR"
    if kind in ("warning", "refused"):
        return "WARN"
    return "INFO"


def from_json(obj: dict[str, Any]) -> EventLine:
    """An event from one JSON line of the event log (``safety.events`` format)."""
    kind = str(obj.get("kind", ""))
    text = obj.get("message") or f"{kind} {obj.get('cause', '')}".strip()
    return EventLine(int(obj.get("cycle", 0)), level_of(kind, str(obj.get("cause", ""))), str(text))


class EventFeed:
    """Reads new records of an ``EventSource`` incrementally (from one thread: the feed thread)."""

    def __init__(self, source: EventSource) -> None:
        self.source = source
        self._next = 0

    def take(self, up_to_cycle: float = float("inf")) -> list[EventLine]:
        """The new events of cycles ≤ ``up_to_cycle`` (records come in cycle order)."""
        records: Sequence[EventRecordLike] = self.source.records
        out: list[EventLine] = []
        end = len(records)  # the loop may append meanwhile; the rest is read next time
        while self._next < end and records[self._next].cycle <= up_to_cycle:
            r = records[self._next]
            out.append(EventLine(int(r.cycle), level_of(r.kind, r.cause), r.message(self.source.joint_names)))
            self._next += 1
        return out
