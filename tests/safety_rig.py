"""A lockstep test rig for the safety supervisor: Plant + SimJointInterface + SafetySupervisor + RuckigStopLaw.

Not a test module. Each ``step`` runs one cycle in the loop's order (``safety.verdict``) and keeps a
per-cycle record so that tests can find the first cycle whose data shows a fault and compare it with
the supervisor's detection cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drivers.sim_backend import SimJointInterface
from drivers.sim_backend.build import make_plant
from exort.loop.stop_laws import RuckigStopLaw, StopSettings
from exort.model import RobotModel
from hal.types import FloatArray, JointCommand, JointState
from safety.events import EventLog, EventRecord
from safety.interaction import InteractionMonitor, InteractionSettings
from safety.limits import LimitSet
from safety.monitors import MonitorSettings
from safety.reactions import Cause, Reaction
from safety.state import Event, RunState
from safety.supervisor import SafetySupervisor, SupervisorConfig
from safety.verdict import Action

PERIOD = 0.001
Q0 = np.array([0.4, 0.3, 0.1, 1.0, 0.0])
ROM = np.array([[-0.2, 1.6], [-0.1, 1.4], [-0.8, 0.8], [0.2, 2.2], [-1.0, 1.0]])

Controller = Callable[[float, JointState], FloatArray | None]


def make_limits(
    robot: RobotModel, rom: FloatArray = ROM, rom_margin: float = 0.05, thermal_time: float = 2.0
) -> LimitSet:
    return LimitSet.from_arrays(
        robot.joint_names,
        position_limits=robot.position_limits,
        rom=rom,
        rom_margin=rom_margin,
        velocity_max=robot.velocity_limit,
        torque_peak=robot.torque_peak,
        torque_continuous=robot.torque_continuous,
        thermal_time_at_peak=thermal_time,
        torque_rate_max=robot.torque_rate_limit,
    )


@dataclass
class Cycle:
    """What one cycle measured, decided and wrote."""

    cycle: int
    t: float
    q: FloatArray
    dq: FloatArray
    state: RunState
    action: Action
    command: FloatArray
    brake: bool
    tau_ctrl: FloatArray | None


@dataclass
class Rig:
    """The loop of ``safety.verdict`` on the simulator, one ``step`` per cycle."""

    robot: RobotModel
    q0: FloatArray = field(default_factory=lambda: Q0.copy())
    reactions: dict[Cause, Reaction] = field(default_factory=dict)
    settings: MonitorSettings = field(default_factory=MonitorSettings)
    joint_torque: Callable[[float], FloatArray] | None = None
    stop: StopSettings = field(default_factory=StopSettings)
    arm: bool = True
    rom: FloatArray = field(default_factory=lambda: ROM.copy())
    thermal_time: float = 2.0
    interaction_limit: FloatArray | None = None  # the interaction monitors' bound [N·m] (None: no monitors)
    interaction: InteractionSettings = field(default_factory=InteractionSettings)

    def __post_init__(self) -> None:
        self.plant = make_plant(self.robot, joint_torque=self.joint_torque)
        self.joints = SimJointInterface(self.plant, self.robot.joint_names, period_s=PERIOD, q0=self.q0)
        self.joints.configure()
        self.joints.activate()
        self.limits = make_limits(self.robot, self.rom, thermal_time=self.thermal_time)
        self.law = RuckigStopLaw(self.robot, PERIOD, self.stop)
        self.log = EventLog(self.robot.joint_names)
        self.sup = SafetySupervisor(
            self.limits, PERIOD, self.law,
            config=SupervisorConfig(monitors=self.settings, reactions=self.reactions), log=self.log,
            interaction=None if self.interaction_limit is None else InteractionMonitor(
                self.interaction_limit, self.interaction, PERIOD),
        )
        self.k = 0
        self.history: list[Cycle] = []
        self.q_hold = self.q0.copy()
        self.read_hook: Callable[[JointState], JointState] | None = None
        self.overrun: Callable[[int], bool] = lambda k: False
        if self.arm:
            self.sup.fire(Event.ARM, "test")
            self.run_until(lambda: self.sup.state is RunState.HOLD, 1000)
            self.sup.fire(Event.START, "test")

    def pd_gravity(self, q_ref: FloatArray) -> Controller:
        """A PD + gravity controller to a fixed pose (the controller under supervision)."""
        kp = np.array([200.0, 200.0, 60.0, 80.0, 10.0])
        kd = 0.1 * kp

        def control(t: float, s: JointState) -> FloatArray:
            return np.asarray(self.robot.gravity(s.q) - kp * (s.q - q_ref) - kd * s.dq)

        return control

    def resist(self, joint: int, stiffness: float = 5000.0, damping: float = 300.0) -> FloatArray:
        """A patient holding ``joint`` at Q0: a stiff damped spring (pass as the plant's joint_torque)."""
        tau = np.zeros(self.robot.n)
        tau[joint] = -stiffness * (self.plant.q[joint] - Q0[joint]) - damping * self.plant.dq[joint]
        return tau

    def step(self, controller: Controller | None = None, q_ref: FloatArray | None = None) -> Cycle:
        state = self.joints.read()
        if self.read_hook is not None:
            state = self.read_hook(state)
        verdict = self.sup.check(self.k, state, overrun=self.overrun(self.k))
        tau: FloatArray | None = None
        if verdict.action is Action.CONTROL:
            control = controller or self.pd_gravity(self.q_hold)
            try:
                tau = control(self.k * PERIOD, state)
            except Exception as exc:  # the drill: the controller raises
                self.sup.controller_failed(exc)
                tau = None
            cmd = self.sup.limit(tau, q_ref)
        else:
            cmd = self.sup.limit(None)
        values = np.zeros(self.joints.n) if cmd.brake else cmd.values.copy()
        self.joints.write(JointCommand(cmd.values.copy(), brake=cmd.brake))
        rec = Cycle(self.k, self.k * PERIOD, state.q.copy(), state.dq.copy(), self.sup.state,
                    self.sup.verdict.action, values, cmd.brake, None if tau is None else np.array(tau))
        self.history.append(rec)
        self.k += 1
        return rec

    def run(self, cycles: int, controller: Controller | None = None, q_ref: FloatArray | None = None) -> None:
        for _ in range(cycles):
            self.step(controller, q_ref)

    def run_until(self, done: Callable[[], bool], max_cycles: int, controller: Controller | None = None) -> int:
        for _ in range(max_cycles):
            if done():
                return self.k
            self.step(controller)
        raise AssertionError(f"condition not reached in {max_cycles} cycles; state {self.sup.state}")

    def faults(self, cause: Cause | None = None) -> list[EventRecord]:
        return [r for r in self.log.records if r.kind == "fault" and (cause is None or r.cause == cause.value)]

    def first_fault(self, cause: Cause) -> EventRecord:
        found = self.faults(cause)
        assert found, f"no {cause.value} fault; events: {[r.message(self.robot.joint_names) for r in self.log.records]}"
        return found[0]


K = 50  # the cycle (after start) at which each fault is injected


def check_reaction(rig: Rig, rec: EventRecord, expected_cycle: int, reaction: Reaction) -> None:
    """Detected in ``expected_cycle``; that cycle's command is the reaction's; the log says so."""
    assert rec.cycle == expected_cycle, f"detected in {rec.cycle}, first shown in {expected_cycle}"
    assert rec.reaction == reaction.value
    c = rig.history[expected_cycle]
    if reaction is Reaction.STOP0:
        assert c.brake and c.action is Action.TORQUE_OFF and (c.command == 0).all()
    else:
        assert not c.brake and c.action is Action.STOP
    assert c.state is RunState.FAULT
    transitions = [r for r in rig.log.records if r.kind == "transition" and r.cycle == expected_cycle]
    assert any(r.event == "fault" and r.after == "FAULT" for r in transitions)
    msg = rec.message(rig.robot.joint_names)
    assert msg and rec.to_dict(rig.robot.joint_names)["message"] == msg


def check_streak_fault(rig: Rig, cause: Cause, start: int, streak: int, reaction: Reaction) -> EventRecord:
    """The first ``cause`` fault is detected in the last cycle of a ``streak`` cycles long that began in cycle
    ``start``, and reacted to with ``reaction``; returns its record."""
    rec = rig.first_fault(cause)
    check_reaction(rig, rec, start + streak - 1, reaction)
    return rec


def first(cycles: list[int]) -> int:
    assert cycles, "the fault never showed in the data"
    return cycles[0]


def edit_from(rig: Rig, start: int, edit: Callable[[JointState], None]) -> None:
    """From cycle ``start`` on, every state the rig reads goes through ``edit`` (on a copy): a sensor or
    drive fault that appears in that cycle and persists."""
    def hook(s: JointState) -> JointState:
        if rig.k >= start:
            s = s.copy()
            edit(s)
        return s

    rig.read_hook = hook


def hold_edited_from(rig: Rig, start: int, edit: Callable[[np.ndarray], None]) -> Controller:
    """The PD + gravity hold at Q0 whose torque goes through ``edit`` (in place) from cycle ``start`` on: a
    controller fault that appears in that cycle and persists."""
    hold = rig.pd_gravity(Q0)

    def law(t: float, s: JointState) -> np.ndarray:
        tau = hold(t, s)
        if rig.k >= start:
            edit(tau)
        return tau

    return law


def resisted(robot: RobotModel, joint: int, **kw: object) -> tuple[Rig, Controller]:
    """A rig whose ``joint`` is held by the patient, and a stiff controller pulling it 0.1 rad away."""
    holder: list[Rig] = []
    rig = Rig(robot, joint_torque=lambda t: holder[0].resist(joint) if holder else np.zeros(5),
              reactions={Cause.TORQUE_RATE: Reaction.WARN}, **kw)  # type: ignore[arg-type]
    holder.append(rig)
    kp = np.array([200.0, 200, 60, 80, 10])
    kp[joint] = 2000.0
    kd = 0.1 * kp
    kd[joint] = 5.0
    start = rig.k

    def stiff(t: float, s: JointState) -> np.ndarray:
        target = Q0.copy()
        target[joint] += min(0.5 * (rig.k - start) * PERIOD, 0.1)
        return np.asarray(robot.gravity(s.q) - kp * (s.q - target) - kd * s.dq)

    return rig, stiff
