"""Telemetry for one run: the Rerun writer on the chosen sinks and the flight recorder, wired to a loop.

``exort run`` builds one ``SessionTelemetry`` after the ``ControlLoop`` and before ``loop.run``::

    tel = SessionTelemetry(loop.ring, out_dir, sinks, rate_hz=..., recording_id=..., exercise_names=...)
    for worker in tel.workers: loop.watch(worker)      # a failed or dead writer process is a fault for the loop
    tel.start()
    ... loop.run() ...
    tel.close()                                         # drain, flush, dump a pending flight record
    summary["telemetry"] = tel.summary()                # rows written / dropped, dumps

Both consumers register their own ring reader (from the oldest row) and run in their own child process
(``telemetry.child``), which drains the loop's shared-memory ring at 10 Hz and never makes the loop wait;
the loop's process only feeds them the new safety events (and the Rerun writer the CAN counters) at
10 Hz. With no sink (``--rerun off``) only the flight recorder runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from exort.paths import DEFAULT_ROBOT
from exort.telemetry.event_feed import EventSource
from exort.telemetry.flight_recorder import FlightRecorderProcess, FlightSettings
from exort.telemetry.live_writer import LiveSpec, RerunWriter
from exort.telemetry.rerun_writer import numeric_fields
from exort.telemetry.ring import Ring
from exort.telemetry.sinks import DEFAULT_BIND, SinkSpec


class SessionTelemetry:
    """The live Rerun writer (when ``sinks`` is not empty) and the flight recorder of one run.

    Args:
        ring: the loop's telemetry ring.
        out_dir: the session folder (flight-recorder dumps go there).
        sinks: the Rerun sinks (``sinks.parse_sinks`` / ``sinks.default_sinks``); [] for none.
        rate_hz: the control rate [Hz].
        recording_id: the Rerun recording id (the session folder's name is a good one).
        bind: the address ``serve`` listens on.
        exercise_names: the session's exercise names, by index.
        events: the safety event log, or None.
        urdf: the robot's URDF for the 3D view (None: none).
        flight_seconds: seconds kept by the flight recorder.
        bus_stats: the CAN driver's counters (``CanMotorInterface.stats``), or None off CAN.
        idle: run the writer processes under ``SCHED_IDLE`` (a real-time loop; False under lockstep).
        scalar_rate_hz: rate of the plotted signals in the live recording [Hz] (0: every cycle).
        wall_clock: the loop runs on the host's clock: the recording gains a ``wall_time`` timeline.
    """

    def __init__(
        self,
        ring: Ring,
        out_dir: str | Path,
        sinks: list[SinkSpec],
        *,
        rate_hz: float,
        recording_id: str,
        bind: str = DEFAULT_BIND,
        exercise_names: tuple[str, ...] = (),
        events: EventSource | None = None,
        urdf: str | Path | None = DEFAULT_ROBOT.parent / "exo5.urdf",
        flight_seconds: float = 10.0,
        bus_stats: object | None = None,
        idle: bool = True,
        scalar_rate_hz: float = 0.0,
        wall_clock: bool = False,
    ) -> None:
        urdf_path = None if urdf is None else str(urdf)
        self.sinks = list(sinks)
        self.writer: RerunWriter | None = None
        if self.sinks:
            spec = LiveSpec(ring.layout, self.sinks, recording_id, bind, tuple(exercise_names), urdf_path,
                            numeric_fields(bus_stats), scalar_rate_hz, wall_clock)
            self.writer = RerunWriter(ring, spec, events=events, bus_stats=bus_stats, idle=idle)
        settings = FlightSettings(rate_hz, flight_seconds, urdf=urdf_path, recording_id=recording_id,
                                  exercise_names=tuple(exercise_names))
        self.flight = FlightRecorderProcess(ring, out_dir, settings, events=events, idle=idle)

    @property
    def workers(self) -> list[RerunWriter | FlightRecorderProcess]:
        """The writers, for ``ControlLoop.watch`` (each has ``error``)."""
        return [self.flight] if self.writer is None else [self.flight, self.writer]

    def start(self) -> None:
        """Start the writer processes (raises ConfigError if a sink cannot be opened)."""
        if self.writer is not None:
            self.writer.start()
        self.flight.start()

    def close(self) -> None:
        """Drain both, flush the recording, write a pending flight dump. Idempotent."""
        try:
            if self.writer is not None:
                self.writer.close()
        finally:
            self.flight.close()

    def summary(self) -> dict[str, Any]:
        """For the session summary: the sinks, the writer's rows written / dropped, the flight dumps."""
        out: dict[str, Any] = {"sinks": [str(s) for s in self.sinks], "flight_recorder": self.flight.summary()}
        if self.writer is not None:
            out["rerun"] = self.writer.summary()
        return out


def format_telemetry(summary: dict[str, Any]) -> str:
    """One line for the end-of-session printout: sinks, rows written and dropped, flight dumps, failures."""
    sinks = ", ".join(summary["sinks"]) or "off"
    text = f"telemetry: {sinks}"
    if "rerun" in summary:
        r = summary["rerun"]
        text += f"; {r['rows']} rows written, {r['dropped']} dropped"
        if "error" in r:
            text += f", writer failed: {r['error']}"
    flight = summary["flight_recorder"]
    if flight["dumps"]:
        text += "; flight recorder: " + ", ".join(f"{d['rrd']} ({d['cause']})" for d in flight["dumps"])
    if "error" in flight:
        text += f"; flight recorder failed: {flight['error']}"
    return text
