"""Rows -> Rerun: ``send_columns``, one call per signal group and batch (``RerunLogger``, ``write_rrd``).

``RerunLogger`` converts a (k, width) block of ``SampleLayout`` rows into Rerun data: the scalar groups
of ``entities.plan_groups`` (``rr.Scalars`` columns on the ``time`` and ``cycle`` timelines), the run
state, exercise/repetition and joint-status *changes* as ``rr.TextLog`` rows with levels, safety events
(``event_feed.EventLine``), the CAN driver's counters (one row per block), and the 3D arms (``robot_view``) at a
reduced rate. The live writer's process (``live_writer``), the flight recorder's dump and ``exort
replay`` (both through ``write_rrd``) all use it, so they produce the same entities.

Nothing here runs in the control loop's process: the live writer and the flight recorder run in child
processes (``telemetry.child``), replay in its own command.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from exort.telemetry.blueprint import default_blueprint
from exort.telemetry.entities import (
    CAN_STATS,
    CYCLE,
    LOG_EVENTS,
    LOG_JOINTS,
    LOG_SESSION,
    LOG_STATE,
    TIME,
    WALL_TIME,
    Group,
    plan_groups,
)
from exort.telemetry.event_feed import EventLine
from exort.telemetry.ring import RUN_STATES, FloatArray, SampleLayout
from exort.telemetry.robot_view import RobotView
from hal.types import JointStatus

#: TextLog level of entering each run state
STATE_LEVELS: dict[str, str] = {
    "IDLE": "INFO", "ARMING": "INFO", "HOLD": "INFO", "RUNNING": "INFO", "PAUSED": "INFO",
    "STOPPING": "WARN", "SAFE_OFF": "WARN", "ESTOP": "CRITICAL", "FAULT": "ERROR",
}
LEVELS = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")


def state_name(code: float) -> str:
    """The run-state name of a ``run_state`` code (``UNKNOWN(<code>)`` when out of range)."""
    i = int(code) if np.isfinite(code) else -1
    return RUN_STATES[i] if 0 <= i < len(RUN_STATES) and i == code else f"UNKNOWN({code:g})"


def status_text(flags: int) -> str:
    """``hal.JointStatus`` flags as ``COMM_LOST|STALE`` (``OK`` for 0)."""
    if flags == 0:
        return "OK"
    names = [f.name for f in JointStatus if f.value and flags & f.value and f.name]
    return "|".join(names) or f"0x{flags:x}"


_SCALARS = rr.Scalars.descriptor_scalars()


def numeric_fields(obj: object | None) -> tuple[str, ...]:
    """The int/float fields of a dataclass instance ([] for None or anything else)."""
    if obj is None or not dataclasses.is_dataclass(obj):
        return ()
    return tuple(f.name for f in dataclasses.fields(obj) if isinstance(getattr(obj, f.name), int | float))


@dataclass(slots=True)
class _PreparedGroup:
    group: Group
    columns: np.ndarray  # absolute row indices, one per series
    scale: np.ndarray

    def lengths(self, k: int) -> np.ndarray:
        """k rows of len(series) scalars each (the partition of the flattened values)."""
        return np.full(k, self.columns.size)


class RerunLogger:
    """Logs sample blocks of one layout into one recording stream (see the module docstring).

    Args:
        rec: the recording stream (its sinks already set).
        layout: the layout of the rows.
        robot: the 3D view, or None for no 3D content.
        pose_rate_hz: rate of the 3D arms [Hz].
        scalar_rate_hz: rate of the plotted signals [Hz] (0: every row); the text logs keep every row.
        flush_period_s: the plotted rows are sent once they span this much session time [s] (0: every
            block), so that each chunk holds many rows; a live viewer's plots lag by as much.
        wall_offset_s: epoch seconds minus the rows' ``stamp`` (the monotonic clock), for a ``wall_time``
            timeline beside ``time`` and ``cycle``; None for none (simulated time).
        exercise_names: names of the session's exercises by index (for ``log/session``).
        bus_fields: names of the CAN counters passed to ``consume`` (``numeric_fields`` of the driver's
            ``stats``), logged on ``can/stats`` at the time of each block's last row; () off CAN.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        layout: SampleLayout,
        *,
        robot: RobotView | None = None,
        pose_rate_hz: float = 30.0,
        scalar_rate_hz: float = 0.0,
        flush_period_s: float = 0.0,
        wall_offset_s: float | None = None,
        exercise_names: Sequence[str] = (),
        bus_fields: Sequence[str] = (),
    ) -> None:
        self.rec = rec
        self.layout = layout
        self.robot = robot
        self.pose_period = 1.0 / pose_rate_hz if pose_rate_hz > 0 else float("inf")
        self.scalar_period = 1.0 / scalar_rate_hz if scalar_rate_hz > 0 else 0.0
        self.flush_period = flush_period_s
        self.wall_offset_s = wall_offset_s
        #: the rows' stamp column for the wall_time timeline (None: no such timeline)
        self._stamp_col = (layout.channel("stamp").offset if wall_offset_s is not None and "stamp" in layout
                           else None)
        self.exercise_names = tuple(exercise_names)
        self.groups = plan_groups(layout)
        self._bus_fields = list(bus_fields)
        self._prepared = [
            _PreparedGroup(
                g,
                np.array([layout.channel(s.channel).offset + s.column for s in g.series]),
                np.array([s.scale for s in g.series]),
            )
            for g in self.groups
        ]
        self._col = {name: layout.channel(name).offset for name in ("t", "cycle") if name in layout}
        self._last_t = float("nan")
        self._block_cycle = np.empty(0)
        self._block_t = np.empty(0)
        self._period = float("nan")
        self._last_pose_slot = -np.inf
        self._last_scalar_slot = -np.inf
        self._pending: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = []
        self._pending_since = float("nan")
        self._last_state = float("nan")
        self._last_progress: tuple[float, float] | None = None
        self._last_status: np.ndarray | None = None

    def log_static(self) -> None:
        """Series names of every group, and the robot's static 3D content."""
        for g in self.groups:
            self.rec.log(g.entity, rr.SeriesLines(names=g.names), static=True)
        if self._bus_fields:
            self.rec.log(CAN_STATS, rr.SeriesLines(names=self._bus_fields), static=True)
        if self.robot is not None:
            self.robot.log_static(self.rec)

    # ---- per block ---------------------------------------------------------------------------------
    def consume(self, rows: FloatArray, dropped: int = 0, bus: Sequence[float] | None = None) -> None:
        """Log one block of rows (oldest first). ``dropped`` rows were lost before it (logged as a warning);
        ``bus`` are the CAN counters (``bus_fields`` order) at the end of the block."""
        k = rows.shape[0]
        if k == 0:
            return
        t = rows[:, self._col["t"]] if "t" in self._col else np.arange(k, dtype=float)
        cycle = rows[:, self._col["cycle"]] if "cycle" in self._col else np.arange(k, dtype=float)
        if dropped:
            self.log_texts(LOG_STATE, t[:1], [f"telemetry writer fell behind: {dropped} rows dropped"], ["WARN"])
            self._last_t = float("nan")  # no period across the gap: it is not the loop's
        pick = self._scalar_rows(t)
        period = t - np.concatenate(([self._last_t], t[:-1]))
        if not self._pending:
            self._pending_since = float(t[0])
        self._pending.append((rows[pick], t[pick], cycle[pick], period[pick]))
        if t[-1] - self._pending_since >= self.flush_period:
            self._send_scalars()
        self._log_changes(rows, t)
        if self._bus_fields and bus is not None:
            values = np.asarray(bus, dtype=float)
            self.rec.send_columns(CAN_STATS, indexes=[rr.TimeColumn(TIME, duration=t[-1:])],
                                  columns=[rr.ComponentColumn(_SCALARS, rr.components.ScalarBatch(values),
                                                              lengths=[values.size])])
        if self.robot is not None and "q" in self.layout:
            self._log_poses(rows, t, cycle)
        self._last_t = float(t[-1])
        self._block_cycle, self._block_t = cycle, t
        if k > 1 and cycle[-1] > cycle[0]:
            self._period = float((t[-1] - t[0]) / (cycle[-1] - cycle[0]))

    def _send_scalars(self) -> None:
        """Send the pending plotted rows: one ``send_columns`` per group (a chunk's own overhead, about a
        kilobyte, would otherwise outweigh a few decimated rows)."""
        if not self._pending:
            return
        rows, t, cycle, period = (np.concatenate(parts) for parts in zip(*self._pending, strict=True))
        self._pending.clear()
        if t.size == 0:
            return
        indexes = self._indexes(rows, t, cycle)
        for p in self._prepared:
            values = rows[:, p.columns] * p.scale
            if p.group.derived == "period":
                values[:, 0] = period * p.scale[0]
            column = rr.ComponentColumn(_SCALARS, rr.components.ScalarBatch(values.ravel()),
                                        lengths=p.lengths(t.size))
            self.rec.send_columns(p.group.entity, indexes=indexes, columns=[column])

    def _scalar_rows(self, t: FloatArray) -> np.ndarray:
        """The rows whose plotted signals are logged: every row, or the first of each ``scalar_period``."""
        if self.scalar_period <= 0.0:
            return np.arange(t.size)
        slots = np.floor(t / self.scalar_period + 1e-9)
        prev = np.concatenate(([self._last_scalar_slot], slots[:-1]))
        self._last_scalar_slot = float(slots[-1])
        return np.flatnonzero(slots != prev)

    def _indexes(self, rows: FloatArray, t: FloatArray, cycle: FloatArray) -> list[rr.TimeColumn]:
        """The timelines of these rows: ``time``, ``cycle`` and, with a wall offset, ``wall_time``."""
        indexes = [rr.TimeColumn(TIME, duration=t), rr.TimeColumn(CYCLE, sequence=cycle.astype(np.int64))]
        if self._stamp_col is not None and self.wall_offset_s is not None:
            indexes.append(rr.TimeColumn(WALL_TIME, timestamp=rows[:, self._stamp_col] + self.wall_offset_s))
        return indexes

    def _log_poses(self, rows: FloatArray, t: FloatArray, cycle: FloatArray) -> None:
        slots = np.floor(t / self.pose_period)
        prev = np.concatenate(([self._last_pose_slot], slots[:-1]))
        pick = np.flatnonzero(slots != prev)
        if pick.size == 0 or self.robot is None:
            return
        self._last_pose_slot = float(slots[-1])
        q = self.layout.view(rows[pick], "q")
        q_d = self.layout.view(rows[pick], "q_d") if "q_d" in self.layout else None
        self.robot.log_poses(self.rec, t[pick], cycle[pick], q, q_d)

    def _log_changes(self, rows: FloatArray, t: FloatArray) -> None:
        lay = self.layout
        if "run_state" in lay:
            codes = lay.view(rows, "run_state")[:, 0]
            prev = np.concatenate(([self._last_state], codes[:-1]))
            idx = np.flatnonzero(codes != prev)
            if idx.size:
                texts, levels = [], []
                for i in idx:
                    new = state_name(codes[i])
                    before = "" if np.isnan(prev[i]) else f"{state_name(prev[i])} → "
                    texts.append(f"run state {before}{new}")
                    levels.append(STATE_LEVELS.get(new, "WARN"))
                self.log_texts(LOG_STATE, t[idx], texts, levels)
            self._last_state = float(codes[-1])
        if "exercise" in lay and "repetition" in lay:
            ex = lay.view(rows, "exercise")[:, 0]
            rep = lay.view(rows, "repetition")[:, 0]
            last = self._last_progress or (np.nan, np.nan)
            changed = (ex != np.concatenate(([last[0]], ex[:-1]))) | (rep != np.concatenate(([last[1]], rep[:-1])))
            idx = np.flatnonzero(changed)
            texts = [self._progress_text(ex[i], rep[i]) for i in idx]
            self.log_texts(LOG_SESSION, t[idx], texts, ["INFO"] * len(texts))
            self._last_progress = (float(ex[-1]), float(rep[-1]))
        if "status" in lay:
            st = lay.view(rows, "status").astype(np.int64)
            first = self._last_status if self._last_status is not None else np.zeros((1, st.shape[1]), np.int64)
            prev_rows = np.vstack((first, st[:-1]))
            texts, levels, times = [], [], []
            for i, c in zip(*np.nonzero(st != prev_rows), strict=True):
                flags = int(st[i, c])
                texts.append(f"{lay.joint_names[c]}: {status_text(flags)}")
                levels.append("INFO" if flags & ~int(JointStatus.BRAKE_ENGAGED) == 0 else "WARN")
                times.append(t[i])
            if texts:
                self.log_texts(LOG_JOINTS, np.array(times), texts, levels)
            self._last_status = st[-1:].copy()

    def _progress_text(self, ex: float, rep: float) -> str:
        if ex < 0:
            return "approach move to the first posture"
        i = int(ex)
        name = f" {self.exercise_names[i]}" if i < len(self.exercise_names) else ""
        if rep < 0:  # the move to the exercise's start posture (loop_layout)
            return f"exercise {i + 1}{name}: moving to its start posture"
        return f"exercise {i + 1}{name}, repetition {int(rep) + 1}"

    def log_texts(self, entity: str, t: FloatArray, texts: list[str], levels: list[str]) -> None:
        """TextLog rows at times ``t`` [s] (one ``send_columns`` call)."""
        if not texts:
            return
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIME, duration=np.asarray(t, dtype=float))],
            columns=rr.TextLog.columns(text=texts, level=levels),
        )

    @property
    def last_cycle(self) -> float:
        """The newest cycle logged (-inf before the first block)."""
        return float(self._block_cycle[-1]) if self._block_cycle.size else -np.inf

    def time_of(self, cycles: FloatArray) -> FloatArray:
        """Loop time [s] of cycle numbers: exact within the last block, else extrapolated with its period."""
        c, t = self._block_cycle, self._block_t
        if c.size == 0:
            return np.full(len(cycles), np.nan)
        i = np.clip(np.searchsorted(c, cycles), 0, c.size - 1)
        exact = c[i] == cycles
        period = self._period if np.isfinite(self._period) else 0.0
        return np.where(exact, t[i], t[-1] + (cycles - c[-1]) * period)

    def log_events(self, events: Sequence[EventLine]) -> None:
        """Safety events as TextLog rows on ``log/events`` (time from their cycle, see ``time_of``)."""
        if not events:
            return
        cycles = np.array([e.cycle for e in events], dtype=float)
        self.rec.send_columns(
            LOG_EVENTS,
            indexes=[rr.TimeColumn(TIME, duration=self.time_of(cycles)),
                     rr.TimeColumn(CYCLE, sequence=cycles.astype(np.int64))],
            columns=rr.TextLog.columns(text=[e.text for e in events],
                                       level=[e.level if e.level in LEVELS else "WARN" for e in events]),
        )

    def finish(self) -> None:
        """Send the pending rows and flush the stream (blocks until the sinks have the data)."""
        self._send_scalars()
        self.rec.flush()


def write_rrd(
    path: Path,
    layout: SampleLayout,
    rows: FloatArray,
    *,
    recording_id: str,
    robot: RobotView | None = None,
    exercise_names: tuple[str, ...] = (),
    events: list[EventLine] | None = None,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Rows (and optional events) as an .rrd with the default blueprint; ``progress(rows_done)`` after
    each block."""
    rec = rr.RecordingStream("exort", recording_id=recording_id, batcher_config=rr.ChunkBatcherConfig.NEVER())
    rec.set_sinks(rr.FileSink(str(path)), default_blueprint=default_blueprint(plan_groups(layout),
                                                                              robot=robot is not None))
    logger = RerunLogger(rec, layout, robot=robot, exercise_names=exercise_names)
    logger.log_static()
    pending = sorted(events or [], key=lambda e: e.cycle)
    step = 4096
    for i in range(0, rows.shape[0], step):
        logger.consume(rows[i : i + step])
        done = [e for e in pending if e.cycle <= logger.last_cycle]
        logger.log_events(done)
        pending = pending[len(done):]
        if progress is not None:
            progress(min(i + step, rows.shape[0]))
    logger.log_events(pending)
    rec.flush()
    rec.disconnect()
