"""The telemetry ring buffer: one preallocated float64 table, one producer, any number of consumers.

The producer pushes rows: ``ring.push(row)`` copies a staging row laid out by a ``SampleLayout``, or, in
place, ``slot = ring.begin()``, write ``ring.buffer[slot]``, ``ring.publish()`` (the control loop does that).
Neither blocks, allocates or raises: when the buffer is full the oldest row is overwritten. Consumers
(the record writer, the Rerun writer, the flight recorder) each own a ``RingReader`` with its own cursor
(``reader.drain(max_rows)`` returns a copy and how many rows it lost); readers never slow the producer.
Channels that are differences of others (the tracking errors) are computed by the readers.

The ring lives in shared memory (``Ring.attach`` from another process; the segment's naming and freeing:
``telemetry.segments``); a seqlock keeps a reader from returning a half-written row, on any CPU: the writer
fences after announcing a row and before publishing it, the reader after loading ``written`` and before
loading ``started`` (``fence.memory_fence``, a full barrier on x86 and ARM alike). docs/control-loop.md
("The telemetry ring") has the memory-model argument and the rules: one pushing thread, each reader
drained from one thread at a time.

Units: every value is float64 (integers exact up to 2**53); channels carry their own SI units.
``loop_layout`` is the control loop's layout, and its channel names are the contract with the consumers.
Real-time: ``push``, ``begin`` and ``publish`` are safe in the cycle.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exort.telemetry.fence import memory_fence
from exort.telemetry.segments import map_segment, new_name, remove_stale_segments, track, unlink_segment

FloatArray = NDArray[np.float64]

#: The timed phases of one control cycle, in loop order (DESIGN.md); ``time.<phase>`` channels [s].
PHASES: tuple[str, ...] = ("read", "safety", "reference", "control", "write", "telemetry")

#: Codes of the run states (the ``run_state`` channel). ``run_state_code`` maps a name; -1 is unknown.
RUN_STATES: tuple[str, ...] = (
    "IDLE", "ARMING", "HOLD", "RUNNING", "PAUSED", "STOPPING", "SAFE_OFF", "ESTOP", "FAULT",
)
RUN_STATE_CODES: dict[str, float] = {name: float(i) for i, name in enumerate(RUN_STATES)}

#: Codes of the supervisor's action (the ``action`` channel), in ``safety.Action`` order.
ACTIONS: tuple[str, ...] = ("control", "stop", "torque_off")

#: Codes of ``hal.WriteStatus`` (the ``write_status`` channel).
WRITE_STATUSES: tuple[str, ...] = ("ok", "rejected_nonfinite", "driver_error")


def run_state_code(name: str) -> float:
    """The code of a run state name (``RUN_STATES`` index), -1.0 when unknown. Real-time safe."""
    return RUN_STATE_CODES.get(name, -1.0)


@dataclass(frozen=True, slots=True)
class Channel:
    """One named group of columns in a sample row.

    Attributes:
        name: the channel name (``"q"``, ``"diag.sigma"``, ``"time.control"``).
        width: number of columns (n for per-joint channels, 1 for scalars).
        offset: index of the first column in the row.
        unit: SI unit, for documentation and record headers ("" when dimensionless).
        per_joint: True when the columns are the joints in robot order.
    """

    name: str
    width: int
    offset: int
    unit: str = ""
    per_joint: bool = False

    @property
    def columns(self) -> slice:
        """The slice of this channel in a row."""
        return slice(self.offset, self.offset + self.width)


class SampleLayout:
    """Named channels of a sample row, in order.

    Args:
        channels: ``(name, width, unit, per_joint)`` tuples in row order; names must be unique.
        joint_names: the robot's joint names (used for column labels of per-joint channels).
        differences: ``(name, a, b)``: channel ``name`` is ``a − b``, computed by the ring's readers
            (``fill_differences``) rather than by the producer, which may leave it unset. Every row a
            reader returns has it; the ring's own buffer does not.
    """

    def __init__(
        self, channels: Iterable[tuple[str, int, str, bool]], joint_names: Sequence[str] = (),
        differences: Iterable[tuple[str, str, str]] = (),
    ) -> None:
        self.joint_names = tuple(joint_names)
        self.channels: dict[str, Channel] = {}
        offset = 0
        for name, width, unit, per_joint in channels:
            if name in self.channels:
                raise ValueError(f"duplicate telemetry channel {name!r}")
            if width < 1:
                raise ValueError(f"telemetry channel {name!r} has width {width}; it must be >= 1")
            if per_joint and width != len(self.joint_names):
                raise ValueError(
                    f"per-joint channel {name!r} has width {width}, "
                    f"but there are {len(self.joint_names)} joints"
                )
            self.channels[name] = Channel(name, width, offset, unit, per_joint)
            offset += width
        self.width = offset
        self.differences = tuple(differences)
        for name, a, b in self.differences:
            widths = {self.channel(c).width for c in (name, a, b)}
            if len(widths) != 1:
                raise ValueError(f"telemetry channel {name!r} = {a} − {b}: the three widths differ")
        self._difference_slices = [(self.slice(n), self.slice(a), self.slice(b)) for n, a, b in self.differences]

    def fill_differences(self, rows: FloatArray) -> None:
        """Compute the ``differences`` channels of a (k, W) table in place."""
        for out, a, b in self._difference_slices:
            np.subtract(rows[..., a], rows[..., b], out=rows[..., out])

    def __contains__(self, name: object) -> bool:
        return name in self.channels

    def channel(self, name: str) -> Channel:
        """The channel called ``name``; KeyError naming the known channels otherwise."""
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no telemetry channel {name!r}; channels: {', '.join(self.channels)}") from None

    def slice(self, name: str) -> slice:
        """The column slice of channel ``name``."""
        return self.channel(name).columns

    def view(self, rows: FloatArray, name: str) -> FloatArray:
        """Channel ``name`` of ``rows``: shape (k, width) for a (k, W) table, (width,) for one row.

        A view, not a copy: writing into the view of a staging row (or of a ring slot) fills that row.
        """
        return rows[..., self.slice(name)]

    def row(self) -> FloatArray:
        """A new zeroed staging row (start-up only)."""
        return np.zeros(self.width)

    def labels(self) -> list[str]:
        """One label per column: ``q.elbow_flexion`` for per-joint channels, ``name[i]`` for other vectors,
        ``name`` for scalars. Used as the record's CSV header."""
        out: list[str] = []
        for ch in self.channels.values():
            if ch.per_joint:
                out.extend(f"{ch.name}.{j}" for j in self.joint_names)
            elif ch.width == 1:
                out.append(ch.name)
            else:
                out.extend(f"{ch.name}[{i}]" for i in range(ch.width))
        return out

    def columns(self, rows: FloatArray) -> dict[str, FloatArray]:
        """Every channel of a (k, W) table as a dict of (k, width) views."""
        return {name: rows[:, ch.columns] for name, ch in self.channels.items()}


#: The scalar channels of ``loop_layout``, in row order (name, unit); the ``time.<phase>`` channels follow them.
LOOP_SCALARS: tuple[tuple[str, str], ...] = (
    ("cycle", ""), ("t", "s"), ("stamp", "s"), ("run_state", ""), ("action", ""), ("write_status", ""),
    ("exercise", ""), ("repetition", ""), ("segment", ""), ("overruns", ""), ("lateness", "s"),
)

#: The per-joint channels of ``loop_layout``, in row order (name, unit), after the phase times; the
#: ``diag.<key>`` channels follow them to the end of the row.
LOOP_JOINT_CHANNELS: tuple[tuple[str, str], ...] = (
    ("q", "rad"), ("dq", "rad/s"), ("ddq", "rad/s^2"),
    ("q_d", "rad"), ("dq_d", "rad/s"), ("ddq_d", "rad/s^2"), ("dddq_d", "rad/s^3"),
    ("e", "rad"), ("de", "rad/s"),
    ("tau_ctrl", "N*m"), ("tau", "N*m"), ("tau_limit", "N*m"), ("tau_meas", "N*m"),
    ("tau_int", "N*m"), ("tau_mode", "N*m"), ("status", ""),
)


def loop_layout(joint_names: Sequence[str], diagnostics: dict[str, int] | None = None) -> SampleLayout:
    """The control loop's standard sample layout (the channels ``exort.loop.control_loop.ControlLoop`` fills).

    Scalars: ``cycle`` (count from 0); ``t`` [s] (loop time: control periods elapsed since cycle 0 × period;
    under realtime, periods skipped after an overrun count, so t follows the wall clock); ``stamp`` [s] (the
    state's ``stamp_ns`` / 1e9); ``run_state`` (``RUN_STATES`` code); ``action`` (``ACTIONS`` code);
    ``write_status`` (``WRITE_STATUSES`` code); ``exercise`` (index in the session, from 0); ``repetition``
    (index within the exercise from 0; -1 during the move to the exercise's start posture, which for exercise
    0 is the approach from wherever the arm was); ``segment`` (index of the session step, i.e. of the current
    smoothed target); ``overruns`` (total so far); ``lateness`` [s] (how late this cycle woke up against its
    deadline); ``time.<phase>`` [s] (compute time of each ``PHASES`` entry in this cycle, except
    ``time.telemetry``, which is the previous cycle's).

    Per joint (n columns, robot order): ``q``, ``dq``, ``ddq`` (measured estimate), ``q_d``, ``dq_d``,
    ``ddq_d``, ``dddq_d`` (the reference), ``e`` = q − q_d, ``de`` = q̇ − q̇_d (both computed by the
    readers: ``SampleLayout.differences``), ``tau_ctrl`` (the
    controller's output before limiting; the written command when the supervisor's
    stop law is in charge), ``tau`` (the command written), ``tau_limit``
    (the per-joint clamp in force), ``tau_meas`` (the driver's measured/applied torque), ``tau_int`` (the
    interaction torque the person applies: the driver's sensor, else the loop's estimate; NaN with neither),
    ``tau_mode`` (the interaction mode's own torque on its virtual arm, environment and walls; NaN in
    passive), ``status``
    (``hal.JointStatus`` flags), and one ``diag.<key>`` per controller diagnostic (NaN while not in CONTROL; width from
    ``diagnostics``: key -> width).
    """
    n = len(joint_names)
    chans: list[tuple[str, int, str, bool]] = [(name, 1, unit, False) for name, unit in LOOP_SCALARS]
    chans += [(f"time.{p}", 1, "s", False) for p in PHASES]
    chans += [(name, n, unit, True) for name, unit in LOOP_JOINT_CHANNELS]
    for key, width in (diagnostics or {}).items():
        chans.append((f"diag.{key}", width, "", width == n))
    return SampleLayout(chans, joint_names, differences=(("e", "q", "q_d"), ("de", "dq", "dq_d")))


_HEADER = 64  # bytes before the table: the counters ``started`` and ``written`` (int64), one cache line


@dataclass(frozen=True, slots=True)
class RingHandle:
    """What another process needs to map a ring (picklable): ``Ring.attach(handle)``.

    Attributes:
        name: the shared-memory segment's name (a file in ``segments.SHM_DIR``).
        layout: the row layout.
        capacity: rows [rows].
    """

    name: str
    layout: SampleLayout
    capacity: int


class Ring:
    """A preallocated ring of ``capacity`` sample rows in shared memory (see the module docstring).

    Args:
        layout: the row layout.
        capacity: number of rows kept [rows]; at 1 kHz, 8192 rows are about 8 s.

    Attributes:
        handle: for ``Ring.attach`` in another process.
        buffer: the (capacity, width) table (a view of the shared segment).
    """

    def __init__(self, layout: SampleLayout, capacity: int, *, _attach: str | None = None) -> None:
        if capacity < 1:
            raise ValueError(f"ring capacity must be >= 1, not {capacity}")
        self.layout = layout
        self.capacity = int(capacity)
        if _attach is None:
            remove_stale_segments()  # of sessions whose processes were all killed
        name = _attach or new_name()
        size = _HEADER + self.capacity * layout.width * 8
        self._map = map_segment(name, size, create=_attach is None)
        if _attach is None:
            track(name)  # unlinked even if this process is killed
        # the owner unlinks the name once: at close(), or when the ring is collected or the process exits
        self._unlink = weakref.finalize(self, unlink_segment, name, tracked=True) if _attach is None else None
        self.handle = RingHandle(name, layout, self.capacity)
        self._seq = memoryview(self._map)[:16].cast("q")  # [0] started, [1] written
        self.buffer = np.frombuffer(self._map, dtype=np.float64, count=self.capacity * layout.width,
                                    offset=_HEADER).reshape(self.capacity, layout.width)
        if _attach is None:
            self.buffer.fill(0.0)  # prefault: every page is allocated now, not by push
        self._readers: dict[str, RingReader] = {}
        self._lock = threading.Lock()  # guards the reader table only; push never takes it

    def close(self) -> None:
        """Remove the segment's name now (the owner only; idempotent). The mapping stays valid, so a late
        push or drain still works; a consumer that has not attached yet no longer can."""
        if self._unlink is not None:
            self._unlink()

    @classmethod
    def attach(cls, handle: RingHandle) -> Ring:
        """The ring of ``handle``, created by another process (which owns and unlinks it)."""
        return cls(handle.layout, handle.capacity, _attach=handle.name)

    @property
    def written(self) -> int:
        """Rows pushed since creation (the next row's sequence number). Monotonic."""
        return int(self._seq[1])

    @property
    def started(self) -> int:
        """Pushes begun (``written`` + 1 while a push is copying, else ``written``)."""
        return int(self._seq[0])

    def push(self, row: FloatArray) -> None:
        """Copy one row (shape (width,)) into the next slot, overwriting the oldest when full.

        Real-time safe: no allocation, no lock, never blocks. The caller guarantees the shape (a staging
        row comes from ``layout.row()``).
        """
        self.buffer[self.begin()] = row
        self.publish()

    def begin(self) -> int:
        """Start a push in place: announce the next row and return its slot, the row of ``buffer`` to write.

        Every column of that slot must then be written (it holds a row ``capacity`` older) before
        ``publish``; readers never return it before. Real-time safe.
        """
        seq = self._seq
        w = seq[1]
        seq[0] = w + 1  # announce: the slot of row w - capacity is being overwritten
        memory_fence()  # the announcement is visible before any of the slot's new data
        return w % self.capacity

    def publish(self) -> None:
        """End the push that ``begin`` started: the row becomes visible to the readers. Real-time safe."""
        memory_fence()  # the row's data is visible before its sequence number
        self._seq[1] = self._seq[0]

    def reader(self, name: str, *, start: str = "oldest") -> RingReader:
        """Register a consumer called ``name``.

        Args:
            start: ``"oldest"`` to begin at the oldest row still held, ``"now"`` to see only rows
                pushed from now on.

        Raises:
            ValueError: the name is taken or ``start`` is unknown.
        """
        if start not in ("oldest", "now"):
            raise ValueError(f"start must be 'oldest' or 'now', not {start!r}")
        with self._lock:
            if name in self._readers:
                raise ValueError(f"a ring reader called {name!r} exists already")
            w = self.written
            cursor = max(0, w - self.capacity) if start == "oldest" else w
            r = RingReader(self, name, cursor)
            self._readers[name] = r
            return r

    def readers(self) -> list[RingReader]:
        """The registered readers."""
        with self._lock:
            return list(self._readers.values())

    def remove(self, reader: RingReader) -> None:
        """Unregister a reader (its name may then be reused)."""
        with self._lock:
            self._readers.pop(reader.name, None)

    def latest(self, max_rows: int) -> FloatArray:
        """A copy of the newest ``max_rows`` rows (fewer if fewer were pushed), oldest first.

        For the flight recorder's snapshot; rows that the producer overwrote during the copy are left
        out, so the result may be shorter than asked. Not for the real-time thread (allocates).
        """
        w = self.written
        begin = max(0, w - min(max_rows, self.capacity))
        rows, _ = self._copy(begin, w)
        return rows

    def _copy(self, begin: int, end: int) -> tuple[FloatArray, int]:
        """Rows [begin, end) as a copy, and how many at the start were lost to overwriting (seqlock)."""
        cap = self.capacity
        if end <= begin:
            return np.empty((0, self.layout.width)), 0
        memory_fence()  # no row is read before the caller's load of ``written`` (end)
        rows = self.buffer[np.arange(begin, end) % cap]  # fancy indexing: a copy, wrap-around handled
        memory_fence()  # ``started`` is loaded after every row is copied
        # Row k is overwritten by the push of row k + cap, which has started once started > k + cap.
        first_valid = self.started - cap
        lost = max(0, min(end, first_valid) - begin)
        rows = rows[lost:]
        self.layout.fill_differences(rows)
        return rows, lost


class RingReader:
    """One consumer's cursor into a ``Ring``. Create it with ``Ring.reader``.

    Attributes:
        name: the consumer's name.
        cursor: sequence number of the next row this reader will return.
        dropped: rows this reader lost by falling behind, in total.
    """

    def __init__(self, ring: Ring, name: str, cursor: int) -> None:
        self.ring = ring
        self.name = name
        self.cursor = cursor
        self.dropped = 0

    @property
    def lag(self) -> int:
        """Rows pushed but not yet drained by this reader (may exceed the capacity)."""
        return self.ring.written - self.cursor

    def drain(self, max_rows: int | None = None) -> tuple[FloatArray, int]:
        """The unread rows (at most ``max_rows``, oldest first) as a (k, width) copy, and how many rows
        were dropped since the previous call because this reader fell more than ``capacity`` behind.

        Never blocks the producer. Allocates: call it from the consumer's thread, not the loop.
        """
        ring = self.ring
        end = ring.written
        begin = max(self.cursor, end - ring.capacity)
        dropped = begin - self.cursor
        if max_rows is not None:
            end = min(end, begin + max(0, max_rows))
        rows, lost = ring._copy(begin, end)
        dropped += lost
        self.cursor = end
        self.dropped += dropped
        return rows, dropped
