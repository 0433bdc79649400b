"""``exort run``: run a therapy session on the exoskeleton (default: the default session, simulator, real time).

Examples::

    exort run                                    # default session and patient, simulator, real time
    exort run --fast --json s.json               # lockstep (as fast as the CPU allows), summary to s.json
    exort run --session reach_to_mouth --patient configs/patients/default.yaml --controller pd_gravity

    exort run --fast --inject push@3.0:elbow_flexion --json s.json   # a fault drill (see exort.operator_io.drills)

The safety supervisor (``safety.supervisor``, configured by ``--safety``, default
``configs/safety/default.yaml``) guards every cycle. Ctrl-C or SIGTERM is a category-2 stop (Ruckig
deceleration within the stop time, then a gravity-compensated hold), held ``hold`` seconds, then the
joints are disabled (brakes) and the summary is printed; a second Ctrl-C deactivates at once. On a
terminal the keys p (pause/resume), s (stop), e or space (e-stop) and r (reset) act on the run; under
the real-time policy ``exort ctl pause|resume|stop|estop|reset|end|status`` does the same from another
terminal through an owner-only Unix socket (``--socket``). A latched ESTOP / FAULT waits for a reset
in real time; under ``--fast`` the run ends once the stop has settled. Every run leaves a record
directory (``--out``, default ``runs/<session>-<time>``) with ``meta.json``, ``cycles.f64`` (written
while running; ``exort export`` turns it into CSV), ``events.jsonl`` (the safety event log, fsynced on
every fault) and ``summary.json`` (which includes the event log and, for drills, ``faults_injected``).
On the simulator the default deploy config paces the loop (``scheduler.policy: paced``, see
``exort.loop.scheduler``): the simulated arm advances one period per cycle and pauses while the process is
stalled; under the ``realtime`` policy the plant follows the wall clock through stalls instead.

On CAN (``--backend can_motor --deploy CONFIG``, real time at the config's SYNC rate) ``--can-log FILE``
captures the bus (.asc, .blf, .log), the config's CAN e-stop frame is an e-stop input of the supervisor,
an operator reset (key r, ``exort ctl reset``) first fault-resets the drives in FAULT, and the summary
has a ``can`` section: TPDO deadline misses, late TPDOs, bad frames, bus state, each drive's CiA-402
state and the drive events (EMCY, heartbeat lost / back, reboots, bus state, e-stop frames).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, TextIO, cast

from exort.paths import CONFIG_DIR
from exort.telemetry.sinks import add_arguments as add_rerun_arguments

if TYPE_CHECKING:
    from safety.supervisor import SafetySupervisor

DEFAULT_DEPLOY = CONFIG_DIR / "deploy" / "sim.yaml"
PREFERRED_CONTROLLERS = ("adtsmc_exp", "computed_torque")


def default_controller() -> str:
    """``adtsmc_exp`` when its config exists, else the best available baseline."""
    for name in PREFERRED_CONTROLLERS:
        if (CONFIG_DIR / "controllers" / f"{name}.yaml").is_file():
            return name
    return "pd_gravity"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--session", default="shoulder_flexion", help="session YAML (path or name in configs/sessions)")
    p.add_argument("--patient", default="default", help="patient profile YAML (path or name in configs/patients)")
    p.add_argument("--controller", default=None, help=f"controller name or YAML (default: {default_controller()})")
    p.add_argument("--backend", choices=("sim", "can_motor"), default="sim", help="joint backend (default: sim)")
    p.add_argument("--deploy", default=None, help="deploy config (default: configs/deploy/sim.yaml)")
    p.add_argument("--rate", type=float, default=None, help="control rate [Hz] (default: the deploy config's)")
    p.add_argument("--fast", action="store_true", help="lockstep: simulated time, as fast as the CPU allows")
    p.add_argument("--json", type=Path, default=None, help="also write the summary to this JSON file")
    p.add_argument("--out", type=Path, default=None, help="record directory (default: runs/<session>-<time>)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds to hold after Ctrl-C before stopping")
    p.add_argument("--quiet", action="store_true", help="no live display (and no operator keys)")
    p.add_argument("--safety", default=None,
                   help="safety config: thresholds, reactions, stop laws (default: configs/safety/default.yaml)")
    p.add_argument("--inject", action="append", default=[], metavar="KIND@TIME[:JOINT]",
                   help="fault drill on the simulator (repeatable): nan, push, freeze, overrun, "
                        "controller_exception, estop, saturate; e.g. push@3.0:elbow_flexion")
    p.add_argument("--can-log", type=Path, default=None, metavar="FILE",
                   help="--backend can_motor: capture every CAN frame to FILE (.asc, .blf or .log)")
    p.add_argument("--socket", default=None, metavar="PATH|off",
                   help="control socket for `exort ctl` (default: served in real time at "
                        "$XDG_RUNTIME_DIR/exort/ctl.sock or /tmp/exort-<uid>/ctl.sock; not under --fast unless given; "
                        "a given PATH's folder must exist, mode 0700)")
    add_rerun_arguments(p)


@dataclass
class Assembled:
    """Everything a run needs, built and validated, joints configured (not yet active)."""

    loop: Any  # ControlLoop
    supervisor: Any  # SafetySupervisor
    drill: Any  # FaultDrill or None
    session: Any  # Session
    reference: Any  # SessionReference
    controller_name: str
    backend: str
    rate_hz: float
    policy: str


def assemble(
    *,
    session: str = "shoulder_flexion",
    patient: str = "default",
    controller: str | None = None,
    backend: str = "sim",
    deploy: str | None = None,
    rate: float | None = None,
    fast: bool = False,
    hold_s: float = 1.0,
    safety: str | None = None,
    inject: list[str] | None = None,
    can_log: Path | None = None,
) -> Assembled:
    """Load and check every config, build the joints, controller, session reference and loop.

    On CAN (``backend="can_motor"``) the driver's e-stop input (the config's ``estop`` frame) goes to
    ``supervisor.set_estop_input``, and ``can_log`` captures every frame on the bus.

    Raises:
        ConfigError: any config problem (names the file and the key).
    """
    from exort.assembly.deploy_config import RUN_COMMAND_MODE, load_deploy, sim_plant_options
    from exort.assembly.plant import make_plant
    from exort.assembly.safety_config import DEFAULT_SAFETY, build_supervisor, check_position_quantum, load_safety
    from exort.config import read_yaml
    from exort.controllers import make_controller
    from exort.loop.control_loop import ControlLoop
    from exort.loop.scheduler import Scheduler, SchedulerConfig
    from exort.model import load_robot
    from exort.operator_io.drills import FaultDrill, check_within, parse_inject
    from exort.paths import find_config
    from exort.trajectory.patient import load_patient
    from exort.trajectory.session import SessionReference, load_session
    from hal.config_section import Section
    from hal.errors import ConfigError
    from hal.registry import get_driver_class
    from safety.events import EventLog
    from safety.monitors import BackgroundFaults

    robot = load_robot()
    if backend == "can_motor" and deploy is None:
        raise ConfigError(
            "--backend can_motor needs --deploy CONFIG (a CAN deploy config in configs/deploy, e.g. "
            "exo5_vcan_500hz; for emulated drives start `exort emulate CONFIG` first)"
        )
    deploy_path = find_config(deploy, "deploy", "no such deploy config") if deploy else DEFAULT_DEPLOY
    dsec = Section(read_yaml(deploy_path), str(deploy_path))
    sched_cfg = SchedulerConfig.from_section(dsec.section("scheduler", {}))
    can_config = None
    if backend == "can_motor":  # the bus sets the rate: the loop runs at the deploy config's SYNC rate
        can_config = load_deploy(deploy_path, robot=robot, command_mode=RUN_COMMAND_MODE)  # CST drives only
        if rate is not None and rate != can_config.rate_hz:
            raise ConfigError(f"--rate {rate:g} Hz differs from the CAN config's rate_hz {can_config.rate_hz:g}; "
                              "change the config (its bus load is checked there)", file=str(deploy_path))
        rate = can_config.rate_hz
        if sched_cfg.policy != "realtime":
            raise ConfigError(f"{sched_cfg.policy} paces a simulated plant; a CAN bus runs real drives in real "
                              "time: use policy: realtime", file=str(deploy_path), key="scheduler.policy")
    if rate is not None and rate != sched_cfg.rate_hz:
        if not 1.0 <= rate <= 100_000.0:
            raise ConfigError(f"--rate {rate:g} Hz is outside [1, 100000]")
        sched_cfg = SchedulerConfig(rate, sched_cfg.policy, min(sched_cfg.busy_wait_s, 0.5 / rate),
                                    sched_cfg.fifo_priority, sched_cfg.lock_memory, sched_cfg.cpus)
    if can_log is not None:
        from drivers.can_motor.capture import FORMATS

        if backend != "can_motor":
            raise ConfigError("--can-log captures a CAN bus; it needs --backend can_motor")
        if can_log.suffix.lower() not in FORMATS:
            raise ConfigError(f"--can-log {can_log}: the format must be one of {', '.join(FORMATS)}")
    if fast:
        if backend != "sim":
            raise ConfigError("--fast (lockstep) needs the simulator; the can_motor backend runs in real time")
        sched_cfg = SchedulerConfig(sched_cfg.rate_hz, "lockstep", sched_cfg.busy_wait_s)
    prof = load_patient(patient, robot)
    sess = load_session(session, prof, rate_hz=sched_cfg.rate_hz)
    ctl_name = controller or default_controller()
    ctl = make_controller(ctl_name, robot)
    period = 1.0 / sched_cfg.rate_hz
    background = BackgroundFaults()
    safety_cfg = load_safety(safety or DEFAULT_SAFETY)
    supervisor = build_supervisor(
        safety_cfg, robot, period, rom=prof.range_of_motion,
        patient_velocity=prof.base_limits.velocity, log=EventLog(robot.joint_names, background=background),
        background=background,
    )
    drill = None
    if inject:
        if backend != "sim":
            raise ConfigError("--inject drills run on the simulator only (--backend sim)")
        injections = [parse_inject(spec, robot.joint_names) for spec in inject]
        check_within(injections, sess.duration, f"session {sess.name!r}")
        drill = FaultDrill(injections, supervisor.limits, period, lockstep=sched_cfg.policy != "realtime")
        ctl = drill.wrap_controller(ctl)
    if backend == "sim":
        if dsec.has("drives") or dsec.has("bus"):
            raise ConfigError("this is a CAN deploy config; run it with --backend can_motor", file=str(deploy_path))
        psec = dsec.section("plant", {})
        options = sim_plant_options(psec, min_rate_hz=sched_cfg.rate_hz)
        if options["encoder_resolution"] is not None:
            check_position_quantum(safety_cfg, [options["encoder_resolution"]] * robot.n, robot.joint_names,
                                   sched_cfg.rate_hz, file=str(deploy_path), key="plant.encoder_resolution")
        plant = make_plant(robot, **options, joint_torque=drill.external_torque if drill is not None else None)
        if drill is not None:
            drill.attach_plant(plant)
        psec.done()
        dsec.done()
        sim_cls: Any = get_driver_class("sim")
        joints = sim_cls(
            plant, robot.joint_names, period_s=period, q0=prof.rest,
            clock="wall" if sched_cfg.policy == "realtime" else "lockstep",  # paced, lockstep: loop-driven
        )
    else:
        assert can_config is not None
        if can_config.velocity_mapped:
            check_position_quantum(safety_cfg, [d.scaling.rad_per_count for d in can_config.drives],
                                   can_config.joint_names, can_config.rate_hz, file=str(deploy_path),
                                   key="drives (2π / (counts_per_rev × gear_ratio))")
        can_cls: Any = get_driver_class("can_motor")
        joints = can_cls(can_config, robot.joint_names, clock="wall", can_log=can_log,
                         on_estop=lambda pressed: supervisor.set_estop_input(pressed, "CAN e-stop"))
    joints.configure()
    reference = SessionReference(sess)
    try:
        loop = ControlLoop(
            joints, ctl, reference, supervisor, robot, Scheduler(sched_cfg), hold_s=hold_s, drill=drill,
        )
    except BaseException:
        joints.shutdown()
        raise
    return Assembled(loop, supervisor, drill, sess, reference, ctl_name, backend, sched_cfg.rate_hz,
                     sched_cfg.policy)


class DriveResetInputs:
    """The supervisor as the operator inputs (keys, ``exort ctl``) see it when the joints are CiA-402 drives.

    A reset first asks the drives in FAULT for a fault reset (``CanMotorInterface.reset_faults``: a rising
    edge of controlword bit 7 with the next cyclic writes; the power stage stays off, brakes engaged) and
    waits, for at most ``cycles`` control cycles (and ``max_wait_s``), for every drive to leave FAULT and
    its EMCY to be reset, then queues the supervisor's RESET, which the supervisor refuses, naming the
    cause, while a drive still reports a fault. Every other request and attribute goes to the supervisor
    unchanged. Called from the input threads, never from the control loop's (it sleeps).
    """

    def __init__(self, supervisor: Any, joints: Any, cycles: int = 20, max_wait_s: float = 10.0) -> None:
        self._supervisor = supervisor
        self._joints = joints
        self._cycles = cycles
        self._max_wait_s = max_wait_s

    def request(self, event: Any, source: str = "operator", cause: str = "") -> Any:
        from safety.state import Event

        joints = self._joints
        if Event(event) is Event.RESET and joints.reset_faults():
            first = joints.stats.cycles
            deadline = time.monotonic() + self._max_wait_s
            while joints.faulted and joints.stats.cycles - first < self._cycles and time.monotonic() < deadline:
                # the drives' state changes only at a read(): look once a control period (a 5 ms poll took
                # most of the one emulated CPU of the test VM, and the TPDOs came late for it)
                time.sleep(joints.period_s)
        return self._supervisor.request(event, source, cause)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._supervisor, name)


class LiveDisplay:
    """One status line, redrawn on a terminal (every ``interval_s``) or printed every 5 s otherwise."""

    def __init__(self, run: Assembled, stream: TextIO = sys.stderr, interval_s: float = 0.2) -> None:
        self.run = run
        self.stream = stream
        self.tty = stream.isatty()
        self.interval = interval_s if self.tty else 5.0
        self._last = 0.0

    def line(self) -> str:
        import numpy as np

        loop, ref, sess = self.run.loop, self.run.reference, self.run.session
        ex = sess.exercises[ref.exercise]
        rep = "moving to start" if ref.repetition < 0 else f"rep {ref.repetition + 1}/{ex.repetitions}"
        rms = float(np.degrees(loop.totals.rms_e.max()))
        state = f" | {self.run.supervisor.state}" + (f" ({loop.cause})" if loop.cause else "")
        return (
            f"[{ref.exercise + 1}/{len(sess.exercises)}] {ex.name} — {rep} | "
            f"{loop.t:6.1f} s, {ref.remaining_s:6.1f} s left | RMS err {rms:5.2f}° (worst joint) | "
            f"overruns {loop.scheduler.stats.overruns}{state}"
        )

    def __call__(self, loop: Any) -> None:
        now = time.monotonic()
        if now - self._last < self.interval:
            return
        self._last = now
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def summarise(run: Assembled, outcome: str, wall_s: float) -> dict[str, Any]:
    """The end-of-session summary (JSON-ready)."""
    loop, ref, sess = run.loop, run.reference, run.session
    base = loop.summary()
    sched = base.pop("scheduler")
    return {
        "session": sess.name,
        "session_file": sess.source,
        "patient": sess.patient.name,
        "controller": run.controller_name,
        "backend": run.backend,
        "policy": run.policy,
        "rate_hz": run.rate_hz,
        "outcome": outcome,
        "wall_s": wall_s,
        "repetitions_done": ref.repetitions_done,
        "repetitions_planned": sess.repetitions,
        **base,
        "overruns": sched["overruns"],
        "skipped_cycles": sched["skipped"],
        "jitter_s": sched["jitter_s"],
        "lateness_s": sched["lateness_s"],
        "compute_s": sched["compute_s"],
        "phases_s": sched["phases_s"],
        "realtime": {"applied": loop.scheduler.applied, "warning": loop.scheduler.realtime_warning},
    }


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a small text table."""
    import math

    lines = [
        f"session {s['session']} ({s['outcome']}): {s['duration_s']:.1f} s simulated/run in {s['wall_s']:.1f} s wall, "
        f"{s['repetitions_done']}/{s['repetitions_planned']} repetitions, controller {s['controller']}, "
        f"{s['policy']} at {s['rate_hz']:g} Hz",
        f"{'joint':<20}{'RMS err [°]':>12}{'peak err [°]':>13}{'peak τ [N·m]':>14}",
    ]
    for j in s["rms_error_rad"]:
        lines.append(
            f"{j:<20}{math.degrees(s['rms_error_rad'][j]):>12.3f}{math.degrees(s['peak_error_rad'][j]):>13.3f}"
            f"{s['peak_torque_nm'][j]:>14.2f}"
        )
    jit = s["jitter_s"]
    lines.append(
        f"overruns {s['overruns']} (skipped {s['skipped_cycles']}), jitter p50/p99/max "
        f"{jit['p50'] * 1e6:.0f}/{jit['p99'] * 1e6:.0f}/{jit['max'] * 1e6:.0f} µs, "
        f"compute p50 {s['compute_s']['p50'] * 1e6:.0f} µs"
        + ("" if s["policy"] == "lockstep"  # lockstep applies no real-time settings
           else f", loop under {', '.join(s['realtime']['applied']) or 'the normal policy'}")
    )
    return "\n".join(lines)


def format_safety(s: dict[str, Any]) -> str:
    """The safety lines of the summary: final state, faults, drills."""
    safety = s.get("safety", {})
    faults = [e for e in safety.get("events", []) if e["kind"] == "fault"]
    lines = [f"safety: final state {safety.get('final_state')}, {len(faults)} fault(s)"
             + (f"; latched: {'; '.join(safety['latched_causes'])}" if safety.get("latched_causes") else "")]
    lines += [f"  cycle {e['cycle']}: {e['message']} -> {e['reaction']}" for e in faults[:10]]
    for d in s.get("faults_injected", []):
        found = (f"detected in cycle {d['detected_cycle']} ({d['latency_cycles']} after) by {d['detected_by']}, "
                 f"{d['reaction']}" if d["detected_cycle"] is not None else "NOT detected")
        lines.append(f"  drill {d['inject']}: injected in cycle {d['inject_cycle']}, {found}; final {d['final_state']}")
    return "\n".join(lines)


def format_can(can: dict[str, Any]) -> str:
    """The CAN lines of the summary: bus counters, drive states and the drive / bus events."""
    lines = [f"CAN: {can['cycles']} cycles, {can['missed_tpdos']} TPDOs missed ({can['missed_cycles']} cycles), "
             f"{can['late_tpdos']} late, {can['malformed_frames']} malformed, {can['error_frames']} error frames, "
             f"bus {can['bus_state']} (worst {can['worst_bus_state']})",
             "  drives: " + ", ".join(f"{j} {s}" for j, s in can["drive_states"].items())]
    lines += [f"  {e}" for e in can["events"][:10]]
    return "\n".join(lines)


def _print_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                   file: TextIO | None = None, line: str | None = None) -> None:
    print(f"exort run: warning: {message}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    import warnings

    from exort.loop.scheduler import RealtimeWarning
    from exort.records.record import SessionRecord
    from exort.telemetry.run_telemetry import SessionTelemetry, format_telemetry
    from exort.telemetry.sinks import default_sinks, parse_sinks
    from hal.errors import ExortError

    started = time.strftime("%Y%m%d-%H%M%S")
    from exort.commands.preflight import check_number, check_output_dir, check_output_file
    from exort.operator_io.control_socket import ControlServer, check_socket_path, default_socket_path
    from exort.operator_io.keyboard import KEYS_HELP, KeyboardControl

    # refuse bad values and output paths before anything is built or run
    check_number("--hold", args.hold, 0.0)
    check_output_dir("--out", args.out)
    check_output_file("--json", args.json, created=args.out)  # may go into the record directory
    check_output_file("--can-log", args.can_log)
    socket_path = None if args.socket == "off" else (
        Path(args.socket) if args.socket else (None if args.fast else default_socket_path()))
    if args.socket and socket_path is not None:  # a path given by the user: its folder is not created
        check_socket_path(socket_path, "--socket")
    run_ = assemble(
        session=args.session, patient=args.patient, controller=args.controller, backend=args.backend,
        deploy=args.deploy, rate=args.rate, fast=args.fast, hold_s=args.hold, safety=args.safety,
        inject=args.inject, can_log=args.can_log,
    )
    loop = run_.loop
    sup = run_.supervisor
    out = args.out or Path("runs") / f"{run_.session.name}-{started}"
    record = SessionRecord(loop.ring, out)
    record.start({
        "session": run_.session.name, "session_file": run_.session.source, "patient": run_.session.patient.source,
        "controller": run_.controller_name, "backend": run_.backend, "policy": run_.policy,
        "rate_hz": run_.rate_hz, "started": started, "joints": loop.joints.joint_names,
        "exercises": [{"name": e.name, "repetitions": e.repetitions} for e in run_.session.exercises],
    })
    loop.watch(record)
    sinks = parse_sinks(args.rerun)
    telemetry = SessionTelemetry(
        loop.ring, out, default_sinks(out) if sinks is None else sinks, rate_hz=run_.rate_hz,
        recording_id=out.name, bind=args.rerun_bind, exercise_names=tuple(e.name for e in run_.session.exercises),
        events=getattr(loop.supervisor, "log", None),  # the safety event log (SafetySupervisor.log), if any
        bus_stats=getattr(loop.joints, "stats", None),  # the CAN driver's cycle counters, if on CAN
        idle=not loop.scheduler.lockstep,  # SCHED_IDLE writers only where a real-time wake-up needs the CPU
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
    sup.log.path = out / "events.jsonl"  # the safety event log, in the session record
    sup.log.start()
    # on CAN an operator reset also fault-resets the drives (the loop's supervisor is ``sup`` either way), and a
    # refused one names what the drives say no reset clears (a rebooted drive)
    inputs = sup
    if run_.backend == "can_motor":
        inputs = cast("SafetySupervisor", DriveResetInputs(sup, loop.joints))
        sup.drive_causes = loop.joints.persisting
    server = ControlServer(inputs, socket_path, status=lambda: {"t": round(loop.t, 3), "record": str(out)},
                           create_directory=not args.socket, end=loop.request_stop) if socket_path else None
    keys = KeyboardControl(inputs) if not (args.quiet or args.fast) else None
    display = None if args.quiet else LiveDisplay(run_)
    interrupts = 0

    def on_sigint(signum: int, frame: FrameType | None) -> None:
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:
            raise KeyboardInterrupt
        loop.request_stop("operator stop (Ctrl-C)")

    def on_sigterm(signum: int, frame: FrameType | None) -> None:
        loop.request_stop("operator stop (SIGTERM)")

    previous = signal.signal(signal.SIGINT, on_sigint)
    previous_term = signal.signal(signal.SIGTERM, on_sigterm)
    print(
        f"exort run: {run_.session.name} ({len(run_.session.exercises)} exercises, "
        f"{run_.session.duration:.0f} s planned), patient {run_.session.patient.name}, controller "
        f"{run_.controller_name}, {run_.backend} {run_.policy} at {run_.rate_hz:g} Hz; record {out}",
        file=sys.stderr,
    )
    wall0 = time.perf_counter()
    shutdown_error: ExortError | None = None
    try:
        if server is not None:
            server.start()
            print(f"exort run: control socket {server.path} (exort ctl pause|resume|stop|estop|reset|end|status)",
                  file=sys.stderr)
        if keys is not None and keys.start():
            print(f"exort run: {KEYS_HELP}", file=sys.stderr)
        with warnings.catch_warnings():
            warnings.simplefilter("always", RealtimeWarning)
            warnings.showwarning = _print_warning
            outcome = loop.run(on_cycle=display, every=max(1, round(run_.rate_hz / 50)))
    except BaseException as exc:
        telemetry.flight.trigger(f"run aborted: {exc!r}")  # keep the seconds before the crash
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, previous_term)
        if keys is not None:
            keys.close()
        if server is not None:
            server.close()
        try:
            loop.joints.shutdown()
        except ExortError as exc:  # e.g. a CAN drive still powered: reported once everything is closed
            shutdown_error = exc
        sup.log.close()
        record.close()
        telemetry.close()
        if display is not None:
            display.close()
    if record.error is not None:
        outcome = f"stopped: record writer failed: {record.error!r}"
    summary = summarise(run_, outcome, time.perf_counter() - wall0)
    summary["record"] = str(out)
    summary["telemetry"] = telemetry.summary()
    summary["safety"]["event_log"] = str(sup.log.path)
    if shutdown_error is not None:
        summary["shutdown_error"] = str(shutdown_error)
    if run_.drill is not None:
        summary["faults_injected"] = run_.drill.report(sup)
    if run_.backend == "can_motor":
        summary["can"] = loop.joints.summary()
    record.write_summary(summary)
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    print(format_summary(summary))
    print(format_telemetry(summary["telemetry"]))
    print(format_safety(summary))
    if "can" in summary:
        print(format_can(summary["can"]))
    if shutdown_error is not None:
        print(f"exort run: shutdown failed: {shutdown_error}", file=sys.stderr)
        return 1
    if run_.drill is not None:  # a drill passes when every injected fault was detected
        return 0 if all(d["detected_cycle"] is not None for d in summary["faults_injected"]) else 1
    return 0 if outcome == "completed" or outcome.startswith("stopped: operator") else 1
