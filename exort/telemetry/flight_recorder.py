"""The flight recorder: the last N seconds of full-rate samples in memory, dumped on FAULT or ESTOP.

A ring consumer with its own reader (``DrainThread``, 10 Hz) copies every row into a preallocated
history of ``seconds`` + ``post_s`` at the loop rate (plus one ring's worth of margin). When the
``run_state`` channel *enters* FAULT or ESTOP (or ``trigger(cause)`` is called from any thread), the
recorder waits until ``post_s`` more seconds have arrived (the reaction to the event) and then writes,
into the session folder:

    flight_<k>_<STATE>_cycle<c>.rrd     the window in Rerun, same entities and blueprint as the live view
    flight_<k>_<STATE>_cycle<c>.csv     the same rows as a table, one column per ``SampleLayout`` label

The window is [t_event − seconds, t_event + post_s] (less if the run was shorter). A dump pending at
``finish`` (the run ended first) is written with what is there. Writing happens in the recorder's thread,
never in the control loop; ``dumps`` lists the files written.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exort.telemetry.drain import DrainThread
from exort.telemetry.events import Event, EventSource, level_of
from exort.telemetry.rerun_writer import state_name, write_rrd
from exort.telemetry.ring import FloatArray, RingReader, SampleLayout, run_state_code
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


def write_table(path: Path, layout: SampleLayout, rows: FloatArray, *, chunk_rows: int = 8) -> None:
    """Rows as CSV with the layout's labels as header (``%.17g``: float64 round-trips exactly).

    Formatting holds the GIL: it goes in chunks of ``chunk_rows`` (8 rows: about 0.3 ms) with the GIL
    released in between, so a dump during a stop delays the control loop by at most one chunk.
    """
    line = ",".join(["%.17g"] * layout.width) + "\n"
    with path.open("w") as f:
        f.write(",".join(layout.labels()) + "\n")
        for i in range(0, rows.shape[0], chunk_rows):
            block = rows[i : i + chunk_rows]
            f.write((line * block.shape[0]) % tuple(block.ravel().tolist()))
            time.sleep(0)


class FlightRecorder:
    """Keeps the newest ``seconds`` of rows and dumps them on FAULT / ESTOP (module docstring).

    Args:
        reader: this recorder's ring reader.
        layout: the rows' layout (needs the ``t``, ``cycle`` and ``run_state`` channels).
        out_dir: the session folder.
        rate_hz: the loop rate [Hz] (sizes the history).
        seconds: history kept before the event [s].
        post_s: samples kept after the event before dumping [s].
        robot: the 3D view for the dump's .rrd, or None.
        recording_id: prefix of the dumps' recording ids.
        exercise_names: the session's exercise names by index.
        events: the safety event log (``records`` and ``joint_names``); its records inside the window go
            into the dump's .rrd, and the fault that caused the dump names it.
    """

    def __init__(
        self,
        reader: RingReader,
        layout: SampleLayout,
        out_dir: str | Path,
        *,
        rate_hz: float,
        seconds: float = 10.0,
        post_s: float = 1.0,
        robot: RobotView | None = None,
        recording_id: str = "session",
        exercise_names: tuple[str, ...] = (),
        events: EventSource | None = None,
    ) -> None:
        for name in ("t", "cycle", "run_state"):
            layout.channel(name)
        if not (seconds > 0 and post_s >= 0 and rate_hz > 0):
            raise ValueError(f"flight recorder needs seconds > 0, post_s >= 0, rate > 0; got {seconds}, {post_s}, "
                             f"{rate_hz}")
        self.layout = layout
        self.out_dir = Path(out_dir)
        self.seconds = seconds
        self.post_s = post_s
        self.robot = robot
        self.recording_id = recording_id
        self.exercise_names = exercise_names
        self.events = events
        # the window, plus one drain's worth of rows that may arrive after the window's end
        self.capacity = int(np.ceil((seconds + post_s) * rate_hz)) + 1 + reader.ring.capacity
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
        self._lock = threading.Lock()
        self.dumps: list[Dump] = []
        self.thread = DrainThread(reader, self, rate_hz=10.0, name="flight-recorder")

    # ---- control --------------------------------------------------------------------------------
    def start(self) -> None:
        self.thread.start()

    def close(self) -> None:
        """Drain the rest, write a pending dump, stop the thread. Idempotent."""
        self.thread.close()

    @property
    def error(self) -> BaseException | None:
        """The recorder thread's exception, if it died (the loop treats it as a fault)."""
        return self.thread.error

    def trigger(self, cause: str) -> None:
        """Request a dump around the newest sample (e.g. on a loop exception). Any thread."""
        with self._lock:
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
        with self._lock:
            manual, self._manual = self._manual, None
        if manual is not None and self._pending is None:
            self._pending = (manual, float(rows[-1, self._t]), int(rows[-1, self._c]))
        self._last_state = float(rows[-1, self._s])
        if self._pending is not None and rows[-1, self._t] >= self._pending[1] + self.post_s:
            self._dump()

    def finish(self) -> None:
        with self._lock:
            manual, self._manual = self._manual, None
        if manual is not None and self._pending is None and self._count:
            last = self._window_rows()[-1]
            self._pending = (manual, float(last[self._t]), int(last[self._c]))
        if self._pending is not None:
            self._dump()

    def _store(self, rows: FloatArray) -> None:
        rows = rows[-self.capacity :]
        k = rows.shape[0]
        idx = (self._count + np.arange(k)) % self.capacity
        self._buf[idx] = rows
        self._count += k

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
        events = self._events_between(rows[0, self._c], rows[-1, self._c]) if len(rows) else []
        faults = [e for e in events if e.level in ("ERROR", "CRITICAL") and e.cycle <= cycle]
        if faults:
            cause = f"{cause}: {faults[-1].text}"
        events.append(Event(cycle, "ERROR", f"flight recorder: {cause}"))
        write_table(table, self.layout, rows)
        write_rrd(rrd, self.layout, rows, recording_id=f"{self.recording_id}-flight-{k}", robot=self.robot,
                  exercise_names=self.exercise_names, events=events)
        t_first = float(rows[0, self._t]) if len(rows) else t_event
        self.dumps.append(Dump(cause, t_event, cycle, int(rows.shape[0]), t_first, rrd, table))

    def _events_between(self, first: float, last: float) -> list[Event]:
        """The event log's records of cycles [first, last] as events."""
        if self.events is None:
            return []
        names = self.events.joint_names
        return [Event(int(r.cycle), level_of(r.kind, r.cause), r.message(names))
                for r in list(self.events.records) if first <= r.cycle <= last]

    def summary(self) -> dict[str, object]:
        """For the session summary: the dumps (cause, time, files), the drain counters and, if the recorder
        failed, ``error`` (a dump written by ``close`` fails after the loop stopped watching it)."""
        out: dict[str, object] = {
            "dumps": [{"cause": d.cause, "t_event_s": d.t_event, "cycle": d.cycle, "rows": d.rows,
                       "rrd": d.rrd.name, "table": d.table.name} for d in self.dumps],
            **self.thread.stats.as_dict(),
        }
        if self.error is not None:
            out["error"] = str(self.error)
        return out
