"""The flight recorder: the last N seconds of full-rate samples in memory, dumped on FAULT or ESTOP.

``FlightRecorder`` is the consumer: it copies every row it is given into a preallocated history of
``seconds`` + ``post_s`` at the loop rate (plus one ring's worth of margin). When the ``run_state``
channel *enters* FAULT or ESTOP (or a dump is requested: ``message``), the recorder waits until ``post_s``
more seconds have arrived (the reaction to the event) and then writes, into the session folder:

    flight_<k>_<STATE>_cycle<c>.rrd     the window in Rerun, same entities and blueprint as the live view
    flight_<k>_<STATE>_cycle<c>.csv     the same rows as a table, one column per ``SampleLayout`` label

The window is [t_event − seconds, t_event + post_s] (less if the run was shorter). A dump pending at
``finish`` (the run ended first) is written with what is there; ``dumps`` lists the files written.

``FlightRecorderProcess`` runs it in a child process (``telemetry.child.ChildDrain``, 10 Hz, ``SCHED_IDLE``
with a real-time loop) that drains its own reader of the loop's shared-memory ring, so neither the copies
nor a dump hold the loop's GIL or delay its wake-up. The loop's process only feeds it, at 10 Hz: the new
safety events (their records inside the window go into the dump's .rrd, and the fault that caused the dump
names it) and a pending ``trigger(cause)``.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exort.telemetry.child import ChildBacked, ChildDrain
from exort.telemetry.event_feed import EventFeed, EventLine, EventSource
from exort.telemetry.rerun_writer import state_name, write_rrd
from exort.telemetry.ring import FloatArray, Ring, SampleLayout, run_state_code
from exort.telemetry.robot_view import RobotView

TRIGGER_STATES = ("FAULT", "ESTOP")


@dataclass(frozen=True, slots=True)
class Dump:
    """One flight-recorder dump: the event, its window and the files written."""

    cause: str
    t_event: float
    cycle: int
    rows: int
    t_first: float
    rrd: Path
    table: Path

    def as_dict(self) -> dict[str, object]:
        """For the session summary (file names, not paths: the dumps are in the session folder)."""
        return {"cause": self.cause, "t_event_s": self.t_event, "cycle": self.cycle, "rows": self.rows,
                "rrd": self.rrd.name, "table": self.table.name}


def write_table(path: Path, layout: SampleLayout, rows: FloatArray, *, chunk_rows: int = 1024) -> None:
    """Rows as CSV with the layout's labels as header (``%.17g``: float64 round-trips exactly), formatted
    ``chunk_rows`` at a time."""
    line = ",".join(["%.17g"] * layout.width) + "\n"
    with path.open("w") as f:
        f.write(",".join(layout.labels()) + "\n")
        for i in range(0, rows.shape[0], chunk_rows):
            block = rows[i : i + chunk_rows]
            f.write((line * block.shape[0]) % tuple(block.ravel().tolist()))


@dataclass(frozen=True, slots=True)
class FlightSettings:
    """What a flight recorder keeps and how it names its dumps.

    Attributes:
        rate_hz: the loop rate [Hz] (sizes the history).
        seconds: history kept before the event [s].
        post_s: samples kept after the event before dumping [s].
        urdf: the robot's URDF for the 3D view of the dump's .rrd, or None.
        recording_id: prefix of the dumps' recording ids.
        exercise_names: the session's exercise names by index.
    """

    rate_hz: float
    seconds: float = 10.0
    post_s: float = 1.0
    urdf: str | None = None
    recording_id: str = "session"
    exercise_names: tuple[str, ...] = ()

    def check(self, layout: SampleLayout) -> None:
        """Raise (KeyError, ValueError) unless a flight recorder can run on ``layout`` with these settings."""
        for name in ("t", "cycle", "run_state"):
            layout.channel(name)
        if not (self.seconds > 0 and self.post_s >= 0 and self.rate_hz > 0):
            raise ValueError(f"flight recorder needs seconds > 0, post_s >= 0, rate > 0; got {self.seconds}, "
                             f"{self.post_s}, {self.rate_hz}")


class FlightRecorder:
    """Keeps the newest ``seconds`` of rows and dumps them on FAULT / ESTOP (module docstring).

    Args:
        layout: the rows' layout (needs the ``t``, ``cycle`` and ``run_state`` channels).
        out_dir: the session folder.
        settings: the history, the loop rate and the dumps' names.
        margin_rows: rows that may arrive in one block after the window's end (the ring's capacity).
    """

    def __init__(self, layout: SampleLayout, out_dir: str | Path, settings: FlightSettings, *,
                 margin_rows: int) -> None:
        settings.check(layout)
        rate_hz, seconds, post_s = settings.rate_hz, settings.seconds, settings.post_s
        self.layout = layout
        self.out_dir = Path(out_dir)
        self.seconds = seconds
        self.post_s = post_s
        self.robot = RobotView(settings.urdf, layout.joint_names) if settings.urdf is not None else None
        self.recording_id = settings.recording_id
        self.exercise_names = settings.exercise_names
        self.events: list[EventLine] = []  # received from the feed, in cycle order; older than the history dropped
        # the window, plus one drain's worth of rows that may arrive after the window's end
        self.capacity = int(np.ceil((seconds + post_s) * rate_hz)) + 1 + margin_rows
        self._half_period = 0.5 / rate_hz
        self._buf = np.zeros((self.capacity, layout.width))
        self._count = 0  # rows ever stored
        self._t = layout.channel("t").offset
        self._c = layout.channel("cycle").offset
        self._s = layout.channel("run_state").offset
        self._codes = np.array([run_state_code(s) for s in TRIGGER_STATES])
        self._last_state = np.nan
        self._pending: tuple[str, float, int] | None = None  # (cause, t_event, cycle)
        self._manual: str | None = None
        self.dumps: list[Dump] = []

    def message(self, payload: tuple[list[EventLine], str | None]) -> None:
        """From the feed: new safety events and a requested dump's cause (None: none)."""
        events, cause = payload
        self.events += events
        if cause is not None:
            self._manual = cause

    # ---- consumer -------------------------------------------------------------------------------
    def consume(self, rows: FloatArray, dropped: int) -> None:
        k = rows.shape[0]
        if k == 0:
            return
        self._store(rows)
        if self._pending is None:
            codes = rows[:, self._s]
            prev = np.concatenate(([self._last_state], codes[:-1]))
            entered = np.flatnonzero(np.isin(codes, self._codes) & ~np.isin(prev, self._codes))
            if entered.size:
                i = int(entered[0])
                self._pending = (state_name(codes[i]), float(rows[i, self._t]), int(rows[i, self._c]))
        manual, self._manual = self._manual, None
        if manual is not None and self._pending is None:
            self._pending = (manual, float(rows[-1, self._t]), int(rows[-1, self._c]))
        self._last_state = float(rows[-1, self._s])
        if self._pending is not None and rows[-1, self._t] >= self._pending[1] + self.post_s:
            self._dump()

    def finish(self) -> dict[str, Any]:
        """Write a pending dump (or a requested one) with what there is; returns ``{"dumps": [...]}``."""
        manual, self._manual = self._manual, None
        if manual is not None and self._pending is None and self._count:
            last = self._window_rows()[-1]
            self._pending = (manual, float(last[self._t]), int(last[self._c]))
        if self._pending is not None:
            self._dump()
        return {"dumps": [d.as_dict() for d in self.dumps]}

    def _store(self, rows: FloatArray) -> None:
        rows = rows[-self.capacity :]
        k = rows.shape[0]
        idx = (self._count + np.arange(k)) % self.capacity
        self._buf[idx] = rows
        self._count += k
        if self.events:  # events older than the history can no longer be in a dump
            oldest = self._buf[idx[-1], self._c] - self.capacity
            self.events = [e for e in self.events if e.cycle >= oldest]

    def _window_rows(self) -> FloatArray:
        """Every stored row, oldest first (a copy)."""
        n = min(self._count, self.capacity)
        idx = (self._count - n + np.arange(n)) % self.capacity
        return self._buf[idx]

    def _dump(self) -> None:
        assert self._pending is not None
        cause, t_event, cycle = self._pending
        self._pending = None
        rows = self._window_rows()
        t = rows[:, self._t]
        h = self._half_period  # tolerance for t = cycle × period rounding
        rows = rows[(t >= t_event - self.seconds - h) & (t <= t_event + self.post_s + h)]
        self.out_dir.mkdir(parents=True, exist_ok=True)
        k = len(self.dumps) + 1
        tag = "".join(ch if ch.isalnum() else "_" for ch in cause.split(":")[0])[:24]
        stem = self.out_dir / f"flight_{k}_{tag}_cycle{cycle}"
        table = stem.with_suffix(".csv")
        rrd = stem.with_suffix(".rrd")
        events = [e for e in self.events if rows[0, self._c] <= e.cycle <= rows[-1, self._c]] if len(rows) else []
        faults = [e for e in events if e.level in ("ERROR", "CRITICAL") and e.cycle <= cycle]
        if faults:
            cause = f"{cause}: {faults[-1].text}"
        events.append(EventLine(cycle, "ERROR", f"flight recorder: {cause}"))
        write_table(table, self.layout, rows)
        write_rrd(rrd, self.layout, rows, recording_id=f"{self.recording_id}-flight-{k}", robot=self.robot,
                  exercise_names=self.exercise_names, events=events)
        t_first = float(rows[0, self._t]) if len(rows) else t_event
        self.dumps.append(Dump(cause, t_event, cycle, int(rows.shape[0]), t_first, rrd, table))


def _recorder(out_dir: str, settings: FlightSettings, margin_rows: int, layout: SampleLayout) -> FlightRecorder:
    return FlightRecorder(layout, out_dir, settings, margin_rows=margin_rows)


class FlightRecorderProcess(ChildBacked):
    """A ``FlightRecorder`` in a child process, fed the safety events and dump requests (module docstring).

    Args:
        ring: the loop's ring (a reader ``"flight"`` is registered here, from the oldest row held).
        out_dir, settings: as ``FlightRecorder``'s.
        events: the safety event log (``records`` and ``joint_names``), or None.
        idle: run the child under ``SCHED_IDLE`` (for a real-time loop, as ``live_writer.RerunWriter``).
    """

    def __init__(
        self,
        ring: Ring,
        out_dir: str | Path,
        settings: FlightSettings,
        *,
        events: EventSource | None = None,
        idle: bool = True,
    ) -> None:
        settings.check(ring.layout)  # here, not in the child
        self.feed = EventFeed(events) if events is not None else None
        self._cause: str | None = None
        self._lock = threading.Lock()
        factory = functools.partial(_recorder, str(out_dir), settings, ring.capacity)
        self.child = ChildDrain(ring, "flight", factory, rate_hz=10.0, idle=idle,
                                feed=self._feed, feed_hz=10.0)

    def start(self) -> None:
        """Spawn the recorder's process (raises its error if it cannot start)."""
        self.child.start()

    def close(self) -> None:
        """Let it drain the rest and write a pending dump. Idempotent; never raises (see ``error``)."""
        self.child.close()

    def trigger(self, cause: str) -> None:
        """Request a dump around the newest sample (e.g. on a loop exception). Any thread; delivered at the
        next feed, at the latest by ``close``."""
        with self._lock:
            self._cause = cause

    def _feed(self) -> tuple[list[EventLine], str | None] | None:
        events: list[EventLine] = self.feed.take() if self.feed is not None else []
        with self._lock:
            cause, self._cause = self._cause, None
        return (events, cause) if events or cause is not None else None

    def summary(self) -> dict[str, object]:
        """For the session summary: the dumps (cause, time, files), the rows read and dropped, the child's
        CPU time and, if the recorder failed, ``error`` (a dump written at ``close`` fails after the loop
        stopped watching it)."""
        out: dict[str, object] = {"dumps": [], **self.child.summary}
        if self.error is not None:
            out["error"] = str(self.error)
        return out
