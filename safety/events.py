"""The safety event log: records made in the cycle, written by a background thread.

``EventLog.record`` is called in the control cycle: it appends the record to an in-memory list (the
session summary reads it) and to a hand-off queue, and, for a fault, wakes the writer. It does no I/O
and formats nothing. The writer thread drains the queue, turns each record into one JSON line (message
built here, off the cycle), appends it to the file and flushes; after a batch that holds a fault it
also ``fsync``s, so the fault is on disk before the stop has finished. Other batches are flushed every
``flush_interval`` seconds. A writer failure is stored in ``BackgroundFaults`` (a fault for the loop).

Each line: ``{"kind", "cycle", "t_mono", "t_wall", "before", "after", "event", "cause", "source",
"reaction", "joint", "value", "limit", "message", "q", "dq"}`` with ``t_mono`` from
``time.monotonic_ns()`` and ``t_wall`` from ``time.time_ns()``, both in seconds; NaN is written as null.
"""

from __future__ import annotations

import collections
import json
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from hal.types import FloatArray
from safety.limits import Check, violation_message
from safety.monitors import BackgroundFaults

#: kinds of record
TRANSITION = "transition"  # an accepted state-machine event
REFUSED = "refused"  # a refused event (the reason in ``detail``)
FAULT = "fault"  # a monitor trip or an e-stop: what tripped, its values, the reaction
WARNING = "warning"  # a monitor trip whose reaction is ``warn`` (recorded on onset)

#: message templates for causes that are not a limit comparison
_TEMPLATES: dict[str, str] = {
    "nonfinite_state": "{joint}: the measured state is not finite ({value}); likely cause: a sensor or driver "
    "fault",
    "nonfinite_command": "{joint}: the controller's torque is not finite ({value}); likely cause: a numerical "
    "failure in the controller (division by zero, overflow)",
    "stale_state": "{joint}: the joint state repeated for {value:.0f} cycles (limit {limit:.0f}); likely cause: a "
    "frozen sensor, a lost PDO or a stalled driver{detail}",
    "overrun_streak": "{value:.0f} late cycles in a row (limit {limit:.0f}); likely cause: CPU overload or missing "
    "real-time priority",
    "stall": "the control loop stalled for {value:.4g} s between two states (stall limit {limit:.4g} s): the drives "
    "held its last command all that time; likely cause: the process was stopped or starved of CPU (overload, a "
    "paused VM, swapping)",
    "background_exception": "a background thread failed: {detail}",
    "controller_exception": "the controller raised: {detail}",
    "drive_fault": "{joint}: the drive reports {detail}; likely cause: a drive fault or lost communication",
    "not_following": "{joint}: the drive is enabled but does not follow the command (statusword bit 12 or 4 "
    "lost); likely cause: a drive-internal limit or inhibit, or the power stage's voltage dropped",
    "estop": "e-stop from {source}{detail}",
    "interaction_torque": "{joint}: the person's torque {value:.3g} N·m is above the patient's bound {limit:.3g} N·m"
    "{detail}; the exercise pauses (or stops, as configured)",
    "spasticity_catch": "{joint}: spasticity catch: {value:.3g} N·m opposing the motion (at least {limit:.3g} N·m)"
    "{detail}; the exercise pauses",
}


@dataclass(slots=True)
class EventRecord:
    """One safety event. Built in the cycle (small object, no formatting); serialised by the writer."""

    kind: str
    cycle: int
    mono_ns: int
    wall_ns: int
    before: str
    after: str
    cause: str = ""
    source: str = ""
    event: str = ""
    reaction: str = ""
    joint: int = -1
    value: float = math.nan
    limit: float = math.nan
    check: Check | None = None
    detail: str = ""
    q: FloatArray | None = None
    dq: FloatArray | None = None

    @property
    def urgent(self) -> bool:
        """Faults are fsynced at once."""
        return self.kind == FAULT

    def message(self, joint_names: list[str]) -> str:
        """A one-line description (allocates: never called in the cycle)."""
        joint = joint_names[self.joint] if 0 <= self.joint < len(joint_names) else "all joints"
        if self.check is not None:
            return violation_message(self.check, joint, self.value, self.limit)
        template = _TEMPLATES.get(self.cause)
        if template is not None and self.kind in (FAULT, WARNING):
            detail = self.detail if self.cause in ("background_exception", "controller_exception", "drive_fault") \
                else (f" ({self.detail})" if self.detail else "")
            return template.format(joint=joint, value=self.value, limit=self.limit, detail=detail, source=self.source)
        if self.kind == REFUSED:
            return f"{self.event} refused in {self.before}: {self.detail}"
        text = f"{self.before} -> {self.after} on {self.event}"
        return text + (f" ({self.cause})" if self.cause else "")

    def to_dict(self, joint_names: list[str]) -> dict[str, Any]:
        """The JSON object of this record (NaN -> None)."""
        return {
            "kind": self.kind,
            "cycle": self.cycle,
            "t_mono": self.mono_ns * 1e-9,
            "t_wall": self.wall_ns * 1e-9,
            "before": self.before,
            "after": self.after,
            "event": self.event,
            "cause": self.cause,
            "source": self.source,
            "reaction": self.reaction,
            "joint": joint_names[self.joint] if 0 <= self.joint < len(joint_names) else None,
            "value": _finite_or_none(self.value),
            "limit": _finite_or_none(self.limit),
            "message": self.message(joint_names),
            "q": None if self.q is None else [_finite_or_none(float(v)) for v in self.q],
            "dq": None if self.dq is None else [_finite_or_none(float(v)) for v in self.dq],
        }


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


class EventLog:
    """Append-only safety event log. See the module docstring.

    Args:
        joint_names: joint names, for messages.
        path: the JSON-lines file to append to (None: keep the records in memory only).
        background: where the writer stores its exception (None: re-raise it in ``close``).
        flush_interval: seconds between flushes when no fault is pending.
    """

    def __init__(
        self,
        joint_names: list[str],
        path: str | Path | None = None,
        *,
        background: BackgroundFaults | None = None,
        flush_interval: float = 0.2,
    ) -> None:
        self.joint_names = list(joint_names)
        self.path = Path(path) if path is not None else None
        self.background = background
        self.flush_interval = flush_interval
        self.records: list[EventRecord] = []
        self._queue: collections.deque[EventRecord] = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._thread: threading.Thread | None = None
        self._file: TextIO | None = None
        self._error: BaseException | None = None

    # ---- cycle side -------------------------------------------------------------------------------------
    def record(self, rec: EventRecord) -> None:
        """Keep ``rec`` and hand it to the writer. Real-time safe: two appends, no I/O."""
        self.records.append(rec)
        if self._thread is not None:
            self._queue.append(rec)
            if rec.urgent:
                self._wake.set()

    @staticmethod
    def stamp() -> tuple[int, int]:
        """(monotonic ns, wall ns) now."""
        return time.monotonic_ns(), time.time_ns()

    # ---- lifecycle ----------------------------------------------------------------------------------------
    def start(self) -> None:
        """Open the file (creating its directory) and start the writer. No-op without a path."""
        if self.path is None or self._thread is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("a", encoding="utf-8")
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="exort-event-log", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Write everything pending, fsync, close. Idempotent."""
        thread = self._thread
        if thread is None:
            return
        self._stop = True
        self._wake.set()
        thread.join(timeout=5.0)
        self._thread = None
        if self._file is not None:
            self._drain(force_sync=True)
            self._file.close()
            self._file = None
        if self._error is not None and self.background is None:
            raise self._error

    def __enter__(self) -> EventLog:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def dicts(self) -> list[dict[str, Any]]:
        """Every record as its JSON object (for the session summary)."""
        return [r.to_dict(self.joint_names) for r in self.records]

    # ---- writer thread ------------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop:
                self._wake.wait(self.flush_interval)
                self._wake.clear()
                self._drain(force_sync=False)
        except BaseException as exc:
            self._error = exc
            if self.background is not None:
                self.background.store("event-log writer", exc)

    def _drain(self, *, force_sync: bool) -> None:
        f = self._file
        if f is None:
            return
        urgent = force_sync
        wrote = False
        while self._queue:
            rec = self._queue.popleft()
            f.write(json.dumps(rec.to_dict(self.joint_names)) + "\n")
            urgent = urgent or rec.urgent
            wrote = True
        if wrote or force_sync:
            f.flush()
            if urgent:
                os.fsync(f.fileno())
