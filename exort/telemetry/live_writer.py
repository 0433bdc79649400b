"""The live Rerun writer: a drain thread hands row blocks to a writer *process* that talks to Rerun.

Converting rows to Rerun chunks costs about 0.1 ms of Python per signal group and batch. In the
loop's process that work would hold the GIL the loop needs to wake up on time; in a child process it
does not. So the loop's process only does, at 10 Hz, in a background thread: ``RingReader.drain`` (a
copy), the new safety events (``events.EventFeed``), the CAN counters, and one ``Connection.send`` of
the block (pickled numpy, a memory copy; the write releases the GIL). The child (``multiprocessing``
"spawn", at nice +10 so that it gives way to the loop when both want a CPU) opens the sinks
(``sinks.open_recording``: spawn / connect / serve / save), logs the static content and feeds every block
to a ``RerunLogger``.

Nothing blocks the loop. If the child falls behind, the pipe fills, the drain thread waits in ``send``,
the ring overwrites the oldest rows and ``drain`` counts them (``summary()["dropped"]``). If the child
fails, its message comes back and is stored in ``error`` (the loop treats it as a fault); a child that
cannot open its sinks makes ``open()`` raise, before the session starts. If the loop's process dies,
the child sees the pipe close, flushes what it has and exits.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exort.telemetry.drain import DrainThread
from exort.telemetry.events import Event, EventFeed, EventSource
from exort.telemetry.ring import FloatArray, RingReader, SampleLayout
from exort.telemetry.sinks import DEFAULT_BIND, SinkSpec
from hal.errors import ConfigError, ExortError

START_TIMEOUT_S = 60.0  # importing Rerun in the child takes about 1 s, much more on a loaded machine
CLOSE_TIMEOUT_S = 60.0
WRITER_NICE = 10  # the writer process yields the CPU to the control loop when both want it


@dataclass(frozen=True)
class LiveSpec:
    """What the writer process needs (picklable).

    Attributes:
        layout: the rows' layout.
        sinks: where the recording goes.
        recording_id: the Rerun recording id.
        bind: the address ``serve`` listens on.
        exercise_names: the session's exercise names by index.
        urdf: the URDF of the 3D view (None: no 3D view).
        bus_fields: names of the CAN counters sent with each block (empty off CAN).
    """

    layout: SampleLayout
    sinks: list[SinkSpec]
    recording_id: str
    bind: str = DEFAULT_BIND
    exercise_names: tuple[str, ...] = ()
    urdf: str | None = None
    bus_fields: tuple[str, ...] = field(default_factory=tuple)


def _child_main(conn: multiprocessing.connection.Connection, spec: LiveSpec) -> None:
    """The writer process: open the sinks, then log every block until "close"."""
    try:
        # Ctrl-C reaches the whole process group, and so does a SIGTERM sent to the group (systemd's stop,
        # `timeout`, `kill -TERM -PGID`); the parent turns either into a controlled stop and then closes
        # this process (or kills it: SIGKILL): it must not die first. A dead parent shows as EOF on the pipe.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        os.nice(WRITER_NICE)
        from exort.telemetry.blueprint import default_blueprint
        from exort.telemetry.entities import plan_groups
        from exort.telemetry.rerun_writer import RerunLogger
        from exort.telemetry.robot_view import RobotView
        from exort.telemetry.sinks import open_recording

        robot = RobotView(spec.urdf, spec.layout.joint_names) if spec.urdf is not None else None
        blueprint = default_blueprint(plan_groups(spec.layout), robot=robot is not None, bus=bool(spec.bus_fields))
        rec = open_recording(spec.sinks, blueprint=blueprint, recording_id=spec.recording_id, bind=spec.bind)
        if rec is None:
            raise ConfigError("the live writer was started without a sink")
        logger = RerunLogger(rec, spec.layout, robot=robot, exercise_names=spec.exercise_names,
                             yield_gil=False, bus_fields=spec.bus_fields)
        logger.log_static()
        conn.send(("ready", {"child_startup_cpu_s": round(time.process_time(), 6)}))
        while True:
            try:
                msg = conn.recv()
            except EOFError:  # the parent died: keep what arrived (a valid .rrd up to its last block)
                logger.finish()
                rec.disconnect()
                return
            if msg[0] == "close":
                logger.finish()
                rec.disconnect()
                conn.send(("closed", {"child_cpu_s": round(time.process_time(), 6)}))
                return
            _, rows, dropped, events, bus = msg
            if rows.shape[0]:
                logger.consume(rows, dropped, bus)
            logger.log_events(events)
    except BaseException as exc:  # reported to the parent, which stores it as the writer's error
        with contextlib.suppress(OSError):  # the parent is gone: nobody to tell
            text = str(exc) if isinstance(exc, ConfigError) else f"{type(exc).__name__}: {exc}"
            conn.send(("error", text, isinstance(exc, ConfigError)))


class _Forwarder:
    """The drain thread's consumer: sends each block (with events and counters) to the child."""

    def __init__(self, writer: RerunWriter) -> None:
        self.w = writer

    def consume(self, rows: FloatArray, dropped: int) -> None:
        w = self.w
        w.check_child()
        events = w.feed.take(rows[-1, w.cycle_col]) if w.feed is not None and rows.shape[0] else []
        w.send(("block", rows, dropped, events, w.bus_values()))

    def finish(self) -> None:
        self.w.finish()


class RerunWriter:
    """The live writer (module docstring). ``open()`` starts the child; ``start()`` opens and starts the
    drain thread; ``close()`` drains the rest and waits for the child to flush.

    Args:
        reader: the writer's ring reader.
        spec: the child's settings; ``spec.bus_fields`` are read from ``bus_stats`` for every block.
        events: the safety event log (``records`` and ``joint_names``), or None.
        bus_stats: the CAN driver's counters object, or None.
        rate_hz: drain rate [Hz].
    """

    def __init__(
        self,
        reader: RingReader,
        spec: LiveSpec,
        *,
        events: EventSource | None = None,
        bus_stats: object | None = None,
        rate_hz: float = 10.0,
    ) -> None:
        self.spec = spec
        self.feed = EventFeed(events) if events is not None else None
        self.bus_stats = bus_stats
        self.cycle_col = spec.layout.channel("cycle").offset
        self.thread = DrainThread(reader, _Forwarder(self), rate_hz=rate_hz, name="rerun-forwarder")
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._process = ctx.Process(target=_child_main, args=(child, spec), name="exort-rerun-writer", daemon=True)
        self._child_conn = child
        self._child_error: str | None = None
        self._child_summary: dict[str, Any] = {}
        self._opened = False
        self._closed = False
        self._lock = threading.Lock()

    # ---- lifecycle ------------------------------------------------------------------------------------
    def open(self) -> None:
        """Start the writer process and wait until its sinks are open.

        Raises:
            ConfigError: the child could not open a sink (the message says which and why).
            ExortError: the child failed otherwise or did not start in time.
        """
        self._process.start()
        self._child_conn.close()
        self._opened = True
        if not self._conn.poll(START_TIMEOUT_S):
            self._process.kill()
            raise ExortError(f"the Rerun writer process did not start within {START_TIMEOUT_S:g} s")
        msg = self._recv()
        if msg[0] == "ready":
            self._child_summary.update(msg[1])
        else:
            self._process.join(5.0)
            if msg[2]:
                raise ConfigError(str(msg[1]))
            raise ExortError(f"the Rerun writer process failed to start: {msg[1]}")

    def start(self) -> None:
        """``open`` and start the drain thread."""
        self.open()
        self.thread.start()

    @property
    def pid(self) -> int | None:
        """The writer process's id (None before ``open``)."""
        return self._process.pid

    @property
    def error(self) -> BaseException | None:
        """The forwarder's exception (a child failure included), or None. The loop checks it."""
        return self.thread.error

    def close(self) -> None:
        """Drain the remaining rows, let the child flush and exit. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self.thread.close()
        if self._opened:
            self._process.join(5.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join()
            self._conn.close()

    def summary(self) -> dict[str, float | int | str]:
        """Rows forwarded and dropped, the forwarder's busy and CPU time, the child's CPU time, errors."""
        out: dict[str, float | int | str] = dict(self.thread.stats.as_dict())
        out.update(self._child_summary)
        if self.thread.error is not None:
            out["error"] = str(self.thread.error)
        return out

    # ---- used by the forwarder (drain thread) ----------------------------------------------------------
    def bus_values(self) -> list[float] | None:
        if not self.spec.bus_fields:
            return None
        return [float(getattr(self.bus_stats, f)) for f in self.spec.bus_fields]

    def send(self, msg: tuple[Any, ...]) -> None:
        try:
            self._conn.send(msg)
        except OSError as exc:  # the child is gone
            self.check_child()
            raise ExortError(f"the Rerun writer process is gone ({exc})") from None

    def check_child(self) -> None:
        """Raise the child's reported failure, if any (non-blocking)."""
        if self._child_error is None and self._conn.poll():
            msg = self._recv()
            if msg[0] == "error":
                self._child_error = str(msg[1])
        if self._child_error is not None:
            raise ExortError(f"Rerun writer process failed: {self._child_error}")

    def finish(self) -> None:
        """After the last block: the remaining events, then "close" and the child's acknowledgement."""
        if not self._opened:
            return
        events: list[Event] = self.feed.take() if self.feed is not None else []
        if events:
            self.send(("block", np.empty((0, self.spec.layout.width)), 0, events, None))
        self.send(("close",))
        if not self._conn.poll(CLOSE_TIMEOUT_S):
            raise ExortError(f"the Rerun writer process did not flush within {CLOSE_TIMEOUT_S:g} s")
        msg = self._recv()
        if msg[0] == "error":
            raise ExortError(f"Rerun writer process failed: {msg[1]}")
        self._child_summary.update(msg[1])

    def _recv(self) -> tuple[Any, ...]:
        try:
            msg: tuple[Any, ...] = self._conn.recv()
        except EOFError:
            return ("error", f"the process exited (code {self._process.exitcode})", False)
        return msg
