"""Running one assembled session (``exort.assembly.build.Assembled``) from start to summary.

``run_session`` starts the session record and the telemetry writers, serves the operator inputs (keys,
the ``exort ctl`` socket; a reset first fault-resets the joints: ``FaultResetInputs``), turns Ctrl-C,
SIGTERM and SIGHUP into an operator stop (a second Ctrl-C deactivates at once), runs the loop, then tears
everything down on every exit path (the joints shut down first, so a failed shutdown is reported once
the rest is closed) and writes and prints the summary. Real-time rules: all of this runs outside the
control cycle; the only hook inside it is the live display, every ``rate / 50`` cycles. A run with no operator
input (no socket, no keys) is ``ControlLoop.run_unattended``: a pause or a latched stop ends it. Times in s.
"""

from __future__ import annotations

import json
import signal
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, TextIO

from exort.records.folder import new_record_folder
from exort.telemetry.sinks import DEFAULT_BIND, DEFAULT_RERUN_RATE_HZ
from hal.errors import HalError

if TYPE_CHECKING:
    from exort.assembly.build import Assembled
    from exort.operator_io.control_socket import ControlServer
    from exort.operator_io.display import LiveDisplay
    from exort.operator_io.keyboard import KeyboardControl
    from exort.records.record import RecordWriter
    from exort.telemetry.run_telemetry import SessionTelemetry
    from exort.telemetry.sinks import SinkSpec


@dataclass(frozen=True)
class SessionOptions:
    """How to run an assembled session.

    Attributes:
        started: the start time as ``%Y%m%d-%H%M%S`` (the default record folder's suffix, ``meta.json``).
        out: the record folder (None: a new ``runs/<session>-<started>``, suffixed ``-2``, ``-3``, ... when
            another run started in the same second: ``exort.records.folder``); it must not hold a record.
        json_path: also write the summary there.
        sinks: the Rerun sinks (None: the default ones of the record folder).
        bind: the address a ``serve`` sink listens on.
        rerun_rate_hz: the plotted signals' rate in the Rerun recording [Hz] (0: every cycle).
        socket_path: the control socket (None: none).
        socket_given: the path was given by the user: its folder is not created.
        keys: read the operator keys from the terminal.
        display: show the live status line.
    """

    started: str
    out: Path | None = None
    json_path: Path | None = None
    sinks: list[SinkSpec] | None = None
    bind: str = DEFAULT_BIND
    rerun_rate_hz: float = DEFAULT_RERUN_RATE_HZ
    socket_path: Path | None = None
    socket_given: bool = False
    keys: bool = True
    display: bool = True


def run_session(run: Assembled, options: SessionOptions) -> int:
    """Run ``run`` to its end and print its summary. Returns the exit status: 0 when the session completed or
    the operator stopped it (a drill: when every injection passed, ``FaultDrill.report``), else 1."""
    out = options.out or new_record_folder(Path("runs"), f"{run.session.name}-{options.started}")
    record = _start_record(run, out, options.started)
    telemetry = _start_telemetry(run, out, options, record)
    sup = run.supervisor
    sup.log.path = out / "events.jsonl"  # the safety event log, in the session record
    sup.log.start()
    wall0 = time.perf_counter()
    outcome, shutdown_error = _run_loop(run, out, options, record, telemetry)
    if record.error is not None:
        outcome = f"stopped: record writer failed: {record.error!r}"
    summary = _summary(run, outcome, time.perf_counter() - wall0, out, telemetry, shutdown_error)
    record.write_summary(summary)
    _write_parquet(out)
    if options.json_path:
        options.json_path.write_text(json.dumps(summary, indent=2) + "\n")
    _print_summary(run, summary)
    if shutdown_error is not None:
        print(f"exort run: shutdown failed: {shutdown_error}", file=sys.stderr)
        return 1
    if run.drill is not None:  # a drill passes when each injection's monitor tripped in time and was reacted to
        return 0 if all(d["passed"] for d in summary["faults_injected"]) else 1
    return 0 if outcome == "completed" or outcome.startswith("stopped: operator") else 1


def _write_parquet(out: Path) -> None:
    """The record as Parquet as well (docs/records.md). A failure is reported, never the run's: the raw record
    stays, and ``exort runs`` converts it later."""
    from exort.records.parquet import record_to_parquet

    try:
        record_to_parquet(out)
    except (OSError, ValueError) as exc:
        print(f"exort run: record {out}: no Parquet tables ({exc}); `exort runs` writes them later", file=sys.stderr)


def _start_record(run: Assembled, out: Path, started: str) -> RecordWriter:
    """The session record, started and watched by the loop; on a failed start (the folder holds another
    run's record, the table cannot be created) the joints are shut down."""
    import numpy as np

    from exort.records.record import RecordWriter

    loop, sess = run.loop, run.session
    record = RecordWriter(loop.ring, out)
    meta = {
        "session": sess.name, "session_file": sess.source, "patient": sess.patient.source,
        "controller": run.controller_name, "backend": run.backend, "emulated": run.emulated, "policy": run.policy,
        "rate_hz": run.rate_hz, "started": started, "joints": loop.joints.joint_names,
        "exercises": [{"name": e.name, "repetitions": e.repetitions, "mode": e.mode.name,
                       "mode_params": {k: np.asarray(v).tolist() for k, v in e.mode.params.items()}}
                      for e in sess.exercises],
    }
    try:
        record.start(meta)
    except BaseException:
        record.close()
        loop.joints.shutdown()
        raise
    loop.watch(record)
    return record


def _start_telemetry(run: Assembled, out: Path, options: SessionOptions, record: RecordWriter) -> SessionTelemetry:
    """The telemetry writers, started and watched by the loop; on a failed start everything opened so far
    (record, joints) is closed."""
    from exort.telemetry.run_telemetry import SessionTelemetry
    from exort.telemetry.sinks import default_sinks

    loop = run.loop
    telemetry = SessionTelemetry(
        loop.ring, out, default_sinks(out) if options.sinks is None else options.sinks, rate_hz=run.rate_hz,
        recording_id=out.name, bind=options.bind, exercise_names=tuple(e.name for e in run.session.exercises),
        events=run.supervisor.log, bus_stats=run.driver.counters(loop.joints),
        idle=not loop.scheduler.lockstep,  # SCHED_IDLE writers only where a real-time wake-up needs the CPU
        scalar_rate_hz=options.rerun_rate_hz, wall_clock=not loop.scheduler.lockstep,
    )
    for worker in telemetry.workers:
        loop.watch(worker)
    try:
        telemetry.start()  # a sink that cannot open (spawn without a display) is refused here
    except BaseException:
        telemetry.close()
        record.close()
        loop.joints.shutdown()
        raise
    return telemetry


def _run_loop(run: Assembled, out: Path, options: SessionOptions, record: RecordWriter,
              telemetry: SessionTelemetry) -> tuple[str, HalError | None]:
    """Serve the operator inputs and run the loop; then close everything. Returns the outcome and the error
    of a failed joint shutdown (None: none)."""
    from exort.loop.realtime_os import RealtimeWarning
    from exort.operator_io.display import LiveDisplay
    from exort.operator_io.keyboard import KEYS_HELP

    loop = run.loop
    server, keys = _operator_inputs(run, out, options)
    display = LiveDisplay(loop, run.session, run.reference, run.supervisor) if options.display else None
    _print_start(run, out)
    shutdown_error: HalError | None = None
    try:
        with _operator_signals(run):
            if server is not None:
                server.start()
                print(f"exort run: control socket {server.path} (exort ctl pause|resume|stop|estop|reset|end|status)",
                      file=sys.stderr)
            if keys is not None and keys.start():
                print(f"exort run: {KEYS_HELP}", file=sys.stderr)
            elif server is None:  # nobody could resume a pause or reset a fault
                loop.run_unattended()
            with warnings.catch_warnings():
                warnings.simplefilter("always", RealtimeWarning)
                warnings.showwarning = _print_warning
                outcome = loop.run(on_cycle=display, every=max(1, round(run.rate_hz / 50)))
    except BaseException as exc:
        telemetry.flight.trigger(f"run aborted: {exc!r}")  # keep the seconds before the crash
        raise
    finally:
        shutdown_error = _close(run, server, keys, record, telemetry, display)
    return outcome, shutdown_error


def _operator_inputs(run: Assembled, out: Path,
                     options: SessionOptions) -> tuple[ControlServer | None, KeyboardControl | None]:
    """The control socket and the keys, on the supervisor as ``FaultResetInputs`` sees it; a refused reset
    names what the joints say no reset clears (``JointInterface.persisting``: a rebooted drive)."""
    from exort.operator_io.control_socket import ControlServer
    from exort.operator_io.fault_reset import FaultResetInputs
    from exort.operator_io.keyboard import KeyboardControl

    loop, sup = run.loop, run.supervisor
    sup.drive_causes = loop.joints.persisting
    inputs = FaultResetInputs(sup, loop.joints, lambda: loop.cycle, loop.period_s)
    server = ControlServer(inputs, options.socket_path, status=lambda: {"t": round(loop.t, 3), "record": str(out)},
                           create_directory=not options.socket_given,
                           end=loop.request_stop, cycle=lambda: loop.cycle) if options.socket_path else None
    keys = KeyboardControl(inputs) if options.keys else None
    return server, keys


@contextmanager
def _operator_signals(run: Assembled) -> Iterator[None]:
    """Ctrl-C, SIGTERM and SIGHUP (a closed terminal) as an operator stop (a second Ctrl-C:
    KeyboardInterrupt) while inside."""
    loop = run.loop
    interrupts = 0

    def on_sigint(signum: int, frame: FrameType | None) -> None:
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:
            raise KeyboardInterrupt
        loop.request_stop("operator stop (Ctrl-C)")

    def on_stop_signal(signum: int, frame: FrameType | None) -> None:
        loop.request_stop(f"operator stop ({signal.Signals(signum).name})")

    previous = {signal.SIGINT: signal.signal(signal.SIGINT, on_sigint)}
    for signum in (signal.SIGTERM, signal.SIGHUP):
        previous[signum] = signal.signal(signum, on_stop_signal)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _close(run: Assembled, server: ControlServer | None, keys: KeyboardControl | None, record: RecordWriter,
           telemetry: SessionTelemetry, display: LiveDisplay | None) -> HalError | None:
    """Close the inputs, shut the joints down, close the logs and writers; the shutdown's error, if any."""
    shutdown_error: HalError | None = None
    if keys is not None:
        keys.close()
    if server is not None:
        server.close()
    try:
        run.loop.joints.shutdown()
    except HalError as exc:  # e.g. a CAN drive still powered: reported once everything is closed
        shutdown_error = exc
    run.supervisor.log.close()
    record.close()
    telemetry.close()
    run.loop.ring.close()  # every consumer has finished: the segment's name goes now, not at exit
    if display is not None:
        display.close()
    return shutdown_error


def _summary(run: Assembled, outcome: str, wall_s: float, out: Path, telemetry: SessionTelemetry,
             shutdown_error: HalError | None) -> dict[str, Any]:
    from exort.assembly.summary import summarise

    summary = summarise(run, outcome, wall_s)
    summary["record"] = str(out)
    summary["telemetry"] = telemetry.summary()
    summary["safety"]["event_log"] = str(run.supervisor.log.path)
    if shutdown_error is not None:
        summary["shutdown_error"] = str(shutdown_error)
    if run.drill is not None:
        summary["faults_injected"] = run.drill.report(run.supervisor)
    section = run.loop.joints.summary()
    if run.driver.summary_key is not None and section:
        summary[run.driver.summary_key] = section
    return summary


def _print_start(run: Assembled, out: Path) -> None:
    sess = run.session
    backend = f"{run.backend} (emulated drives)" if run.emulated else run.backend
    print(
        f"exort run: {sess.name} ({len(sess.exercises)} exercises, {sess.duration:.0f} s planned), patient "
        f"{sess.patient.name}, controller {run.controller_name}, {backend} {run.policy} at {run.rate_hz:g} Hz; "
        f"record {out}",
        file=sys.stderr,
    )


def _print_summary(run: Assembled, summary: dict[str, Any]) -> None:
    from exort.assembly.summary import format_safety, format_summary
    from exort.telemetry.run_telemetry import format_telemetry

    print(format_summary(summary))
    print(format_telemetry(summary["telemetry"]))
    print(format_safety(summary))
    key = run.driver.summary_key
    if key is not None and key in summary:
        print(run.driver.format_summary(summary[key]))


def _print_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                   file: TextIO | None = None, line: str | None = None) -> None:
    print(f"exort run: warning: {message}", file=sys.stderr)
