"""The live Rerun writer: a child process drains the loop's shared-memory ring and talks to Rerun.

Converting rows to Rerun chunks costs about 0.1 ms of Python per signal group and batch; in the loop's
process that work (and even the drain's copy of the rows) would hold the GIL the loop needs to wake up on
time. So the writer is a ``telemetry.child.ChildDrain``: a child process ("spawn"; under ``SCHED_IDLE`` with
a real-time loop, so that a waking loop always preempts it) maps the ring, drains its own reader at 10 Hz,
opens the sinks (``sinks.open_recording``: spawn / connect / serve / save), logs the static content and
feeds every block to a ``RerunLogger`` (``LiveConsumer``). All that stays in the loop's process is the feed,
at 10 Hz: the new safety events (``events.EventFeed``) and the CAN counters, sent to the child only when
there are any.

Nothing blocks the loop. If the child falls behind (``SCHED_IDLE`` on a machine whose CPUs other work
keeps busy), the ring overwrites the oldest rows and its reader counts them (``summary()["dropped"]``).
If the child fails, its exception comes back and is stored in ``error`` (the loop treats it as a fault);
a child that cannot open its sinks makes ``start()`` raise, before the session starts. If the loop's
process dies, the child drains what the ring still holds, flushes and exits (a valid .rrd up to the last
row).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exort.telemetry.child import ChildBacked, ChildDrain
from exort.telemetry.event_feed import EventFeed, EventLine, EventSource
from exort.telemetry.ring import FloatArray, Ring, SampleLayout
from exort.telemetry.sinks import DEFAULT_BIND, SinkSpec
from hal.errors import ConfigError

#: the live recording sends its plotted rows in chunks of this much session time [s]: the plots lag by
#: as much, and a chunk's own overhead (about 1 kB) stays small beside its rows
LIVE_FLUSH_S = 0.5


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
        scalar_rate_hz: rate of the plotted signals [Hz] (0: every cycle).
        wall_clock: the rows' stamps are the host's monotonic clock: add the ``wall_time`` timeline.
    """

    layout: SampleLayout
    sinks: list[SinkSpec]
    recording_id: str
    bind: str = DEFAULT_BIND
    exercise_names: tuple[str, ...] = ()
    urdf: str | None = None
    bus_fields: tuple[str, ...] = field(default_factory=tuple)
    scalar_rate_hz: float = 0.0
    wall_clock: bool = False


class LiveConsumer:
    """The writer process's consumer: opens the sinks, then logs every block, its events and counters.

    Built in the child by ``LiveConsumer.factory(spec)``. Raises ``ConfigError`` when a sink cannot be
    opened (``RerunWriter.start`` re-raises it).
    """

    def __init__(self, spec: LiveSpec) -> None:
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
        self.rec = rec
        wall_offset = time.time() - time.monotonic() if spec.wall_clock else None  # this host's, mapped once
        self.logger = RerunLogger(rec, spec.layout, robot=robot, exercise_names=spec.exercise_names,
                                  bus_fields=spec.bus_fields, scalar_rate_hz=spec.scalar_rate_hz,
                                  flush_period_s=LIVE_FLUSH_S, wall_offset_s=wall_offset)
        self.logger.log_static()
        self._events: list[EventLine] = []  # received, not yet logged (their cycles' rows not yet here)
        self._bus: list[float] | None = None

    @staticmethod
    def factory(spec: LiveSpec) -> functools.partial[LiveConsumer]:
        """A picklable ``telemetry.child.Factory``."""
        return functools.partial(_live_consumer, spec)

    def message(self, payload: tuple[list[EventLine], list[float] | None]) -> None:
        """From the feed: new safety events and the CAN counters (None off CAN)."""
        events, bus = payload
        self._events += events
        if bus is not None:
            self._bus = bus

    def consume(self, rows: FloatArray, dropped: int) -> None:
        """Log a block, the counters received since the previous one, and the events of its cycles."""
        if rows.shape[0] == 0:  # nothing to log them at (rows lost while being read: the next block warns)
            return
        bus, self._bus = self._bus, None
        self.logger.consume(rows, dropped, bus)
        self._log_events(self.logger.last_cycle)

    def _log_events(self, up_to_cycle: float) -> None:
        done = [e for e in self._events if e.cycle <= up_to_cycle]
        self._events = self._events[len(done):]  # they come in cycle order
        self.logger.log_events(done)

    def finish(self) -> dict[str, Any]:
        """Log the remaining events, flush the sinks (blocks until they have the data) and disconnect."""
        try:
            self._log_events(np.inf)
            self.logger.finish()
        finally:
            self.rec.disconnect()
        return {}


def _live_consumer(spec: LiveSpec, layout: SampleLayout) -> LiveConsumer:
    return LiveConsumer(spec)


class RerunWriter(ChildBacked):
    """The live writer (module docstring): ``start()`` spawns the child and waits until its sinks are open;
    ``close()`` lets it drain the rest and flush.

    Args:
        ring: the loop's ring (a reader ``"rerun"`` is registered here, from the oldest row held).
        spec: the child's settings; ``spec.bus_fields`` are read from ``bus_stats`` at every feed.
        events: the safety event log (``records`` and ``joint_names``), or None.
        bus_stats: the CAN driver's counters object, or None.
        rate_hz: the child's drain rate [Hz].
        idle: run the child under ``SCHED_IDLE`` (for a real-time loop; under lockstep there is no wake-up to
            protect, and an idle child on a busy machine would only drop rows).
    """

    def __init__(
        self,
        ring: Ring,
        spec: LiveSpec,
        *,
        events: EventSource | None = None,
        bus_stats: object | None = None,
        rate_hz: float = 10.0,
        idle: bool = True,
    ) -> None:
        self.spec = spec
        self.feed = EventFeed(events) if events is not None else None
        self.bus_stats = bus_stats
        fed = self.feed is not None or bool(spec.bus_fields)
        self.child = ChildDrain(ring, "rerun", LiveConsumer.factory(spec), rate_hz=rate_hz, idle=idle,
                                feed=self._feed if fed else None, feed_hz=rate_hz)

    def start(self) -> None:
        """Spawn the writer process; returns once its sinks are open.

        Raises:
            ConfigError: a sink could not be opened (the message says which and why).
            HalError: the child failed otherwise or did not start in time.
        """
        self.child.start()

    def close(self) -> None:
        """Let the child drain the remaining rows, flush and exit. Idempotent; never raises (see ``error``)."""
        self.child.close()

    def summary(self) -> dict[str, float | int | str]:
        """Rows logged and dropped, the child's CPU time (start-up and after), errors."""
        out: dict[str, float | int | str] = {"rows": 0, "dropped": 0, **self.child.summary}
        if self.error is not None:
            out["error"] = str(self.error)
        return out

    def _feed(self) -> tuple[list[EventLine], list[float] | None] | None:
        """The feed (in the parent, 10 Hz): the new events and the counters, or None when there is neither."""
        events: list[EventLine] = self.feed.take() if self.feed is not None else []
        bus = [float(getattr(self.bus_stats, f)) for f in self.spec.bus_fields] if self.spec.bus_fields else None
        return (events, bus) if events or bus is not None else None
