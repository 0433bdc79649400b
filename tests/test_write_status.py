"""A write that reports a failure reaches the supervisor in the same cycle (``Supervisor.written``), as
ros2_control's hardware interfaces return their write status: the supervised loop turns it into a fault
with its cause and reacts in the next cycle's command."""

from __future__ import annotations

import numpy as np

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from exort.assembly.safety_config import build_supervisor, load_safety
from exort.controllers import make_controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.model import load_robot
from exort.telemetry.ring import ACTIONS, WRITE_STATUSES
from exort.trajectory.patient import load_patient
from exort.trajectory.session import SessionReference, load_session
from hal.types import JointCommand, WriteStatus
from safety.reactions import Cause, Reaction
from safety.state import RunState

ROBOT = load_robot()
PERIOD = 1e-3


class FailingWrites(SimJointInterface):
    """The simulated arm, except that from write number ``fail_at`` on ``_write`` reports ``status``
    (and sends nothing), as a driver that lost its bus would."""

    fail_at = -1
    status = WriteStatus.DRIVER_ERROR
    writes = 0

    def _write(self, command: JointCommand) -> WriteStatus:
        self.writes += 1
        if 0 <= self.fail_at <= self.writes - 1:
            return self.status
        return super()._write(command)


def _loop(status: WriteStatus) -> tuple[ControlLoop, FailingWrites]:
    patient = load_patient("default", ROBOT)
    session = load_session("elbow_forearm", patient, rate_hz=1000.0)
    joints = FailingWrites(make_plant(ROBOT), ROBOT.joint_names, period_s=PERIOD, clock="lockstep", q0=patient.rest)
    joints.status = status
    joints.configure()
    sup = build_supervisor(load_safety(), ROBOT, PERIOD, rom=patient.range_of_motion)
    loop = ControlLoop(joints, make_controller("computed_torque", ROBOT), SessionReference(session), sup, ROBOT,
                       Scheduler(SchedulerConfig(1000.0, "lockstep")), ring_capacity=4096)
    return loop, joints


def test_a_failed_write_is_a_drive_fault_reacted_to_in_the_next_cycle() -> None:
    loop, joints = _loop(WriteStatus.DRIVER_ERROR)
    sup = loop.supervisor
    reader = loop.ring.reader("test")
    loop.run(max_cycles=500)  # armed, started, tracking
    assert sup.state is RunState.RUNNING
    fail = loop.cycle  # the cycle whose write fails
    joints.fail_at = joints.writes
    loop.step()
    # the fault is on record in the cycle of the failed write, with its cause and configured reaction
    faults = [r for r in sup.log.records if r.kind == "fault"]
    assert [(r.cycle, r.cause, r.reaction) for r in faults] == [(fail, Cause.DRIVE_FAULT.value, Reaction.STOP0.value)]
    assert sup.state is RunState.FAULT
    loop.step()
    rows, _ = reader.drain()
    action = loop.layout.view(rows, "action")[:, 0]
    status = loop.layout.view(rows, "write_status")[:, 0]
    assert status[fail] == WRITE_STATUSES.index("driver_error")
    assert action[fail] == ACTIONS.index("control")  # that cycle's command had been written already
    assert action[fail + 1] == ACTIONS.index("torque_off")  # drive_fault -> stop0: brakes in the next cycle
    assert np.all(loop.layout.view(rows, "tau")[fail + 1] == 0.0)
    loop.joints.shutdown()


def test_a_refused_command_is_a_nonfinite_command_fault() -> None:
    loop, joints = _loop(WriteStatus.REJECTED_NONFINITE)
    sup = loop.supervisor
    loop.run(max_cycles=500)
    fail = loop.cycle
    joints.fail_at = joints.writes
    loop.step()
    faults = [r for r in sup.log.records if r.kind == "fault"]
    assert [(r.cycle, r.cause) for r in faults] == [(fail, Cause.NONFINITE_COMMAND.value)]
    assert sup.state is RunState.FAULT
    loop.step()
    assert loop.supervisor.verdict.action.value == "stop"  # nonfinite_command -> stop2: the stop law holds
    loop.joints.shutdown()
