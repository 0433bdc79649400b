"""exort's composition root: one therapy session's run (driver, safety, controller, reference, loop).

``assemble`` loads and checks every config and builds the pieces in dependency order: the driver's plan
from the deploy config (``plan_driver``: through the driver registry, ``hal.registry``, so no driver is
named here), then the session at the rate the driver runs at, the controller, the supervisor, a fault
drill, the joints (configured, not active) and the ``ControlLoop``. Rates in Hz, periods in s. Start-up
only; every config problem is a ``ConfigError`` naming the file and the key. The loop's reference is the
session shaped by each exercise's interaction mode (``moded_reference``), and the loop fills the joint
state's interaction torque with the momentum observer where the driver has no sensor.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

from exort.paths import CONFIG_DIR
from hal.types import CommandMode

if TYPE_CHECKING:
    from exort.assembly.safety_config import SafetyConfig
    from exort.controllers.base import Controller
    from exort.interaction.moded_reference import Cue, ModedReference
    from exort.loop.control_loop import ControlLoop
    from exort.loop.scheduler import SchedulerConfig
    from exort.model import RobotModel
    from exort.operator_io.drills import FaultDrill
    from exort.trajectory.patient import PatientProfile
    from exort.trajectory.session import Session, SessionReference
    from hal.factory import DriverPlan
    from hal.registry import DriverEntry
    from safety.supervisor import SafetySupervisor

PREFERRED_CONTROLLERS = ("adtsmc_exp", "computed_torque")
#: what ``exort run`` writes to the joints: torque, always (the controllers' output, the stop and hold laws,
#: through ``safety.verdict``'s limiter), so a driver must take torque commands (CAN drives: CST)
RUN_COMMAND_MODE: Final = CommandMode.TORQUE


def default_controller() -> str:
    """``adtsmc_exp`` when its config exists, else the best available baseline."""
    for name in PREFERRED_CONTROLLERS:
        if (CONFIG_DIR / "controllers" / f"{name}.yaml").is_file():
            return name
    return "pd_gravity"


def driver_choices() -> list[str]:
    """The registered driver names (``exort run --backend``)."""
    from hal.registry import driver_names

    _register_drivers()
    return driver_names()


def _register_drivers() -> None:
    import drivers  # noqa: F401 - each of its packages registers its driver's factory on import


@dataclass(frozen=True)
class Assembled:
    """Everything a run needs, built and validated, joints configured (not yet active); ``emulated``: the
    drives are emulated in this process (``--emulate``), no real one is driven."""

    loop: ControlLoop
    supervisor: SafetySupervisor
    drill: FaultDrill | None
    session: Session
    reference: SessionReference
    driver: DriverPlan
    controller_name: str
    backend: str
    rate_hz: float
    policy: str
    emulated: bool = False

    def run_bare(self, on_cycle: Callable[[ControlLoop], None], every: int = 1) -> str:
        """Run the loop to its end without the session runner's record, telemetry or operator inputs (the
        examples, scripts): ``on_cycle(loop)`` every ``every`` cycles; the joints are shut down and the
        telemetry ring closed however the run ends. Returns the loop's outcome."""
        try:
            return self.loop.run(on_cycle=on_cycle, every=every)
        finally:
            self.loop.joints.shutdown()
            self.loop.ring.close()


@dataclass(frozen=True)
class DriverSetup:
    """A driver's plan, the loop's scheduler config for it and the deploy file both come from."""

    plan: DriverPlan
    scheduler: SchedulerConfig
    deploy_file: str


def plan_driver(backend: str, deploy: str | None, robot: RobotModel, *, rate: float | None = None,
                fast: bool = False, drills: bool = False, capture: Path | None = None,
                emulate: bool = False) -> DriverSetup:
    """Read the deploy config (``deploy``, else the driver's default) for the driver ``backend``: the loop's
    ``scheduler`` section here, every other key by the driver's factory; ``rate`` (``--rate``) and ``fast``
    (lockstep) change the scheduler config where the driver allows it."""
    from exort.assembly.deploy_config import robot_file
    from exort.config import read_yaml
    from exort.loop.scheduler import SchedulerConfig, rate_problem
    from hal.config_section import Section
    from hal.errors import ConfigError
    from hal.factory import DriverRequest
    from hal.registry import driver_entry, get_factory

    _register_drivers()
    entry = driver_entry(backend)
    deploy_path = _deploy_path(entry, deploy)
    dsec = Section(read_yaml(deploy_path), str(deploy_path))
    sched = SchedulerConfig.from_section(dsec.section("scheduler", {}))
    if rate is not None and (problem := rate_problem(rate)) is not None:
        raise ConfigError(f"--rate: {problem}")
    plan = get_factory(backend)(DriverRequest(
        dsec, robot, robot_file(robot), rate_hz=sched.rate_hz if rate is None else rate, rate_given=rate is not None,
        policy=sched.policy, lockstep=fast, drills=drills, capture=capture, command_mode=RUN_COMMAND_MODE,
        emulate=emulate))
    if plan.rate_hz != sched.rate_hz:
        if (problem := rate_problem(plan.rate_hz)) is not None:  # the driver's own rate (a CAN config's rate_hz)
            raise ConfigError(problem, file=str(deploy_path), key="rate_hz")
        sched = SchedulerConfig(plan.rate_hz, sched.policy, min(sched.busy_wait_s, 0.5 / plan.rate_hz),
                                sched.fifo_priority, sched.lock_memory, sched.cpus)
    if fast:
        sched = SchedulerConfig(sched.rate_hz, "lockstep", sched.busy_wait_s)
    return DriverSetup(plan, sched, str(deploy_path))


def _deploy_path(entry: DriverEntry, deploy: str | None) -> Path:
    from exort.paths import find_config
    from hal.errors import ConfigError

    if deploy:
        return find_config(deploy, "deploy", "no such deploy config")
    if entry.default_deploy is None:
        raise ConfigError(f"--backend {entry.name} needs --deploy CONFIG ({entry.deploy_hint})")
    return CONFIG_DIR / "deploy" / f"{entry.default_deploy}.yaml"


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
    record_folder: Path | None = None,
    emulate: bool = False,
) -> Assembled:
    """Load and check every config, build the joints, controller, session reference and loop.

    The supervisor's ``set_estop_input`` is the driver's e-stop input (on CAN the config's ``estop``
    frame), ``can_log`` asks the driver to capture its bus and ``emulate`` to emulate its drives in this
    process. With ``record_folder`` (where the record
    will be written), a session whose record would not fit in that disk's free space is refused before
    the joints, the loop or its shared-memory ring exist.

    Raises:
        ConfigError: any config problem (names the file and the key).
    """
    from exort.assembly.record_budget import check_record_space
    from exort.assembly.safety_config import DEFAULT_SAFETY, load_safety
    from exort.controllers import make_controller
    from exort.model import load_robot
    from exort.trajectory.patient import load_patient
    from exort.trajectory.session import SessionReference, load_session

    robot = load_robot()
    setup = plan_driver(backend, deploy, robot, rate=rate, fast=fast, drills=bool(inject), capture=can_log,
                        emulate=emulate)
    sched = setup.scheduler
    prof = load_patient(patient, robot)
    sess = load_session(session, prof, rate_hz=sched.rate_hz)
    if record_folder is not None:
        check_record_space(record_folder, sess.duration, sched.rate_hz, robot.joint_names)
    ctl_name = controller or default_controller()
    ctl = make_controller(ctl_name, robot)
    safety_cfg = load_safety(safety or DEFAULT_SAFETY)
    supervisor = _supervisor(safety_cfg, robot, prof, 1.0 / sched.rate_hz)
    drill = _drill(inject or [], robot, sess, supervisor, sched)
    if drill is not None:
        ctl = drill.wrap_controller(ctl)
    reference = SessionReference(sess)
    loop = _loop(setup, safety_cfg, robot, prof, supervisor, drill, ctl, reference, hold_s)
    return Assembled(loop, supervisor, drill, sess, reference, setup.plan, ctl_name, backend, sched.rate_hz,
                     sched.policy, emulated=emulate)


def _supervisor(cfg: SafetyConfig, robot: RobotModel, patient: PatientProfile, period_s: float) -> SafetySupervisor:
    from exort.assembly.safety_config import build_supervisor
    from safety.events import EventLog
    from safety.monitors import BackgroundFaults

    background = BackgroundFaults()
    return build_supervisor(
        cfg, robot, period_s, rom=patient.range_of_motion, patient_velocity=patient.base_limits.velocity,
        interaction_limit=patient.max_interaction_torque,
        log=EventLog(robot.joint_names, background=background), background=background,
    )


def _drill(inject: list[str], robot: RobotModel, session: Session, supervisor: SafetySupervisor,
           sched: SchedulerConfig) -> FaultDrill | None:
    """The fault drill of the ``--inject`` specs (None without any)."""
    if not inject:
        return None
    from exort.operator_io.drills import FaultDrill, check_within, parse_inject

    injections = [parse_inject(spec, robot.joint_names) for spec in inject]
    check_within(injections, session.duration, f"session {session.name!r}")
    return FaultDrill(injections, supervisor.limits, 1.0 / sched.rate_hz, lockstep=sched.policy != "realtime")


def _loop(setup: DriverSetup, safety_cfg: SafetyConfig, robot: RobotModel, patient: PatientProfile,
          supervisor: SafetySupervisor, drill: FaultDrill | None, controller: Controller,
          reference: SessionReference, hold_s: float) -> ControlLoop:
    """The driver's joints (its position quantum checked against the frozen-sensor monitor), configured, and
    the loop around them; the joints are shut down again if the loop cannot be built."""
    from exort.assembly.safety_config import check_position_quantum
    from exort.interaction.momentum_observer import MomentumObserver
    from exort.loop.control_loop import ControlLoop
    from exort.loop.scheduler import Scheduler
    from hal.factory import JointsSpec

    sched = setup.scheduler
    quantum = setup.plan.position_quantum
    if quantum is not None:
        check_position_quantum(safety_cfg, quantum.quanta, robot.joint_names, sched.rate_hz, file=setup.deploy_file,
                               key=quantum.key)
    joints = setup.plan.build(JointsSpec(
        tuple(robot.joint_names), 1.0 / sched.rate_hz, "wall" if sched.policy in ("realtime", "sync") else "lockstep",
        patient.rest, on_estop=supervisor.set_estop_input, disturbance=drill,  # paced, lockstep: loop-driven
        patient=patient.simulated))
    joints.configure()
    release = getattr(joints, "last_sync_ns", None) if sched.policy == "sync" else None  # the CAN driver's SYNC
    try:
        return ControlLoop(joints, controller, moded_reference(reference, robot, getattr(joints, "cue", None)),
                           supervisor, robot, Scheduler(sched, release=release), hold_s=hold_s, drill=drill,
                           observer=MomentumObserver(robot, safety_cfg.observer_bandwidth_hz,
                                                     friction=[not s for s in joints.joint_torque_sensor]))
    except BaseException:
        joints.shutdown()
        raise


def moded_reference(reference: SessionReference, robot: RobotModel, cue: Cue | None) -> ModedReference:
    """The session's reference shaped by each exercise's mode, built for ``robot`` and the session's patient;
    ``cue`` shows a simulated patient each goal (None: no patient)."""
    from exort.interaction.mode_config import build_mode, moved_joints
    from exort.interaction.moded_reference import ModedReference

    sess = reference.session
    starts = {st.exercise: st.target for st in reversed(sess.steps) if st.repetition < 0}
    modes = [build_mode(ex.mode, robot, sess.patient.range_of_motion, starts.get(i, sess.home),
                        moved_joints(sess, i)) for i, ex in enumerate(sess.exercises)]
    return ModedReference(reference, modes, cue)
