"""CanMotorInterface against emulated drives (python-can virtual bus): fault resets, e-stop, reboots."""

from __future__ import annotations

import struct
from dataclasses import replace
from pathlib import Path

import can
from can_rig import Rig, config_with, record_controlwords, rig, virtual_config
from safety_rig import make_limits

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import EStopConfig
from drivers.can_motor.emulator import EmulatedDrive
from drivers.can_motor.objects import NmtState
from exort.assembly.deploy_config import load_deploy
from exort.loop.stop_laws import RuckigStopLaw
from exort.model import RobotModel
from exort.operator_io.fault_reset import FaultResetInputs
from hal.types import CommandMode, JointCommand, JointStatus
from safety.events import EventLog
from safety.state import Event, RunState
from safety.supervisor import SafetySupervisor
from safety.verdict import Action

STALE, COMM_LOST, DRIVE_FAULT = JointStatus.STALE, JointStatus.COMM_LOST, JointStatus.DRIVE_FAULT
NOT_ENABLED, BRAKE = JointStatus.NOT_ENABLED, JointStatus.BRAKE_ENGAGED


def test_fault_reset_needs_the_cause_gone(robot: RobotModel) -> None:
    with rig(robot) as r:
        r.run(5)
        r.emu.inject(1, "encoder")
        state = r.run(3)
        assert state.status[0] & DRIVE_FAULT
        r.run(10)  # no reset requested: the driver does not re-enable a faulted drive
        assert r.emu.drives[0].state is State.FAULT
        r.drv.reset_faults()
        r.run(10)
        assert r.emu.drives[0].state is State.FAULT  # encoder still broken: reset refused
        r.emu.clear(1, "encoder")
        r.drv.reset_faults()
        state = r.run(10)
        assert r.emu.drives[0].state is State.OPERATION_ENABLED
        assert state.status[0] == 0  # EMCY reset (0x0000) received, enabled again
        assert "transition 15: SWITCH ON DISABLED" in r.emu.drives[0].events


def test_following_error_in_csp(robot: RobotModel, tmp_path: Path) -> None:
    cfg = load_deploy(config_with(tmp_path, **{"mode: CST": "mode: CSP"})).replace_bus(
        channel="follow")
    with rig(robot, cfg) as r:
        q = r.drv.read().q.copy()
        r.drv.write(JointCommand(q, CommandMode.POSITION))
        r.run(5, JointCommand(q, CommandMode.POSITION))
        far = q.copy()
        far[1] += 0.5  # beyond the 0.05 rad following error window
        state = r.run(3, JointCommand(far, CommandMode.POSITION))
        assert state.status[1] & DRIVE_FAULT
        assert any("0x8611" in e.text for e in r.drv.events)


def test_can_estop_input(robot: RobotModel) -> None:
    presses: list[bool] = []
    cfg = replace(virtual_config(), estop=EStopConfig(cob_id=0x010, payload=b"\x01"))
    with rig(robot, cfg, configure=False) as r:
        r.drv.on_estop = presses.append
        r.drv.configure()
        other = can.Bus(interface="virtual", channel=cfg.bus.channel)
        other.send(can.Message(arbitration_id=0x010, data=b"\x01", is_extended_id=False))
        r.drv.read()
        assert r.drv.estop_pressed and presses == [True]
        other.send(can.Message(arbitration_id=0x010, data=b"\x00", is_extended_id=False))
        other.shutdown()
        r.drv.read()
        assert not r.drv.estop_pressed and presses == [True, False]


def test_fault_reset_while_braking_keeps_the_power_stage_off(robot: RobotModel) -> None:
    """A latched stop writes brake commands every cycle; ``reset_faults()`` still clears a faulted drive
    (transition 15, FAULT -> SWITCH ON DISABLED) and its power stage stays off, the brake engaged."""
    brake = JointCommand.torque_off(5)
    with rig(robot) as r:
        r.run(5)
        r.emu.inject(4, "overcurrent")
        for _ in range(50):
            state = r.cycle(brake)
            if r.emu.drives[3].state is State.FAULT:
                break
        state = r.run(2, brake)
        assert state.status[3] & DRIVE_FAULT and r.drv.faulted
        r.run(5, brake)  # no reset asked: it stays in FAULT
        assert r.emu.drives[3].state is State.FAULT
        assert r.drv.reset_faults() == 1
        state = r.run(5, brake)
        assert r.emu.drives[3].state is State.SWITCH_ON_DISABLED
        assert "transition 15: SWITCH ON DISABLED" in r.emu.drives[3].events
        assert not r.drv.faulted and state.status[3] == JointStatus.NOT_ENABLED | JointStatus.BRAKE_ENGAGED
        assert r.emu.plant.brakes.all()
        assert r.drv.reset_faults() == 0


def test_an_emcy_reset_with_errors_remaining_keeps_the_drive_fault(robot: RobotModel) -> None:
    """CiA 301 EMCY state machine, transition 3: when one of several errors is repaired a producer may send
    error code 0x0000 with the errors that remain in the error register; only a reset with the error register
    clear (transition 5: every error repaired) ends the fault. Node 2 reports two errors, then one reset."""
    with rig(robot) as r:
        r.run(5)
        other = can.Bus(interface="virtual", channel=r.cfg.bus.channel)

        def emcy(code: int, register: int) -> JointStatus:
            other.send(can.Message(arbitration_id=0x082, data=struct.pack("<HB5s", code, register, b""),
                                   is_extended_id=False))
            return JointStatus(int(r.cycle().status[1]))

        try:
            assert emcy(0x2310, 0x03) & DRIVE_FAULT  # over-current: generic + current
            assert emcy(0x4310, 0x09) & DRIVE_FAULT  # over-temperature: generic + temperature
            assert emcy(0x0000, 0x09) & DRIVE_FAULT  # over-current repaired, the temperature error remains
            assert r.drv.faulted
            assert not emcy(0x0000, 0x00) & DRIVE_FAULT  # every error repaired
        finally:
            other.shutdown()


def test_one_reset_request_is_one_fault_reset_edge(robot: RobotModel) -> None:
    """``reset_faults()`` sends one rising edge of controlword bit 7 (CiA 402 transition 15). A drive that
    refuses it (its cause persists) stays in FAULT after the cause goes: clearing it takes another operator
    reset. The request does not stay armed: bit 7 toggling every other cycle until the drive gave in would
    reset a fault that went away by itself, and re-enable the drive, without anyone asking."""
    with rig(robot) as r:
        bus = r.drv.bus
        assert bus is not None
        send, words = bus.send, []

        def recording_send(msg: can.Message, timeout: float | None = None) -> None:
            send(msg, timeout)
            if msg.arbitration_id == 0x201:  # node 1's RPDO: controlword first
                words.append(struct.unpack_from("<H", msg.data)[0])

        bus.send = recording_send  # type: ignore[method-assign]
        r.run(5)
        r.emu.inject(1, "encoder")  # persists: the drive refuses a reset
        r.run(3)
        assert r.emu.drives[0].state is State.FAULT
        words.clear()
        assert r.drv.reset_faults() == 1
        r.run(20)
        r.emu.clear(1, "encoder")  # the cause goes, nobody resets
        state = r.run(20)
        edges = sum(1 for a, b in zip([0, *words], words, strict=False) if b & 0x80 and not a & 0x80)
        assert edges == 1
        assert r.emu.drives[0].state is State.FAULT
        assert not any(e.startswith("transition 15") for e in r.emu.drives[0].events)
        assert state.status[0] & DRIVE_FAULT
        assert r.drv.reset_faults() == 1  # the operator's second reset clears it
        r.run(10)
        assert r.emu.drives[0].state is State.OPERATION_ENABLED


def reboot_self_starting(r: Rig, node: int) -> EmulatedDrive:
    """Drive ``node`` loses power and comes back by itself with its power-on defaults (boot-up message), then
    starts itself (a self-starting node, CiA 302 0x1F80 bit 2) and says OPERATIONAL in its heartbeat (every
    20 ms from then on: its default 0x1017)."""
    drive = r.emu.by_id[node]
    r.emu.power_cycle(node)

    def self_start() -> None:
        drive.nmt = NmtState.OPERATIONAL
        drive.values[(ob.PRODUCER_HEARTBEAT, 0)] = 20
        drive.build_pdos()
        drive.pending_frames.append(drive.heartbeat())

    r.emu.call(self_start)
    return drive


def test_a_rebooted_drive_stays_comm_lost_and_is_never_enabled_again(robot: RobotModel) -> None:
    """Node 4 reboots and starts itself with its power-on defaults (0x6060 = 0, the default 0x6072, 0x1016 = 0:
    it does not watch the master). It is COMM_LOST from the read that gets its boot-up message on, latched
    until the next configure(): through an operator's reset_faults() and the torque commands after it (as
    after the next ARM) it gets disable voltage (0x0000) in every cycle, its power stage stays off and its
    brake engaged, while the other drives are enabled; ``persisting()`` names it. reset_faults() does not
    clear the latch: enabled, the elbow would get zero torque with its brake released."""
    brake = JointCommand.torque_off(5)
    with rig(robot) as r:
        r.run(20)
        words = record_controlwords(r, 4)
        drive = reboot_self_starting(r, 4)
        state = r.cycle(brake)
        assert state.status[3] & COMM_LOST
        assert [e.text for e in r.drv.events if e.kind == "rebooted"] == ["node 4 sent a boot-up message"]
        assert r.drv.reset_faults() == 0  # no drive in FAULT
        r.run(3, brake)
        words[4].clear()
        for _ in range(20):  # gravity compensation
            state = r.cycle()
            assert state.status[3] & COMM_LOST
        assert r.drv.heartbeat.watch[3].nmt == NmtState.OPERATIONAL  # its heartbeat: OPERATIONAL; the latch holds it
        assert words[4] == [bytes([0x00, 0x00])] * 20
        assert drive.state is State.SWITCH_ON_DISABLED and not drive.power_on and r.emu.plant.brakes[3]
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives if d.id != 4)
        assert r.drv.persisting() == [
            "node 4 (elbow_flexion) rebooted: it runs its power-on defaults; re-run configure (restart the session)"]


def test_an_operator_reset_after_a_reboot_is_refused_naming_the_drive(robot: RobotModel) -> None:
    """The supervisor sees a rebooted drive only as COMM_LOST ("a drive still reports a fault or lost
    communication"): given the driver's ``persisting`` (as ``exort run`` wires it on CAN), a refused reset
    also says which drive rebooted and what to do, whatever sent the reset."""
    brake = JointCommand.torque_off(5)
    with rig(robot) as r:
        r.run(20)
        period = r.cfg.period_s
        sup = SafetySupervisor(make_limits(robot), period, RuckigStopLaw(robot, period))
        sup.drive_causes = r.drv.persisting
        reboot_self_starting(r, 4)
        for k in range(3):
            sup.check(k, r.cycle(brake))
        assert sup.state is RunState.FAULT
        inputs = FaultResetInputs(sup, r.drv, lambda: r.drv.stats.cycles, period)
        request = inputs.request(Event.RESET, "ctl", "exort ctl")
        sup.check(3, r.cycle(brake))
        result = request.wait(0.0)
        assert result is not None and not result.accepted and sup.state is RunState.FAULT
        assert result.reason.startswith("cause persists: drive_fault"), result.reason
        assert result.reason.endswith("(node 4 (elbow_flexion) rebooted: it runs its power-on defaults; re-run "
                                      "configure (restart the session))"), result.reason



def test_a_drive_that_stops_following_is_a_not_following_fault_stop0_in_that_cycle(robot: RobotModel) -> None:
    """Fault injection through the whole chain: in CST, RUNNING, node 2's statusword loses bit 12. The
    supervisor records cause ``not_following`` (not ``drive_fault``) for shoulder_abduction in the cycle whose
    read first shows it, reacts stop0 in that cycle (its write is the brake command), and the RPDO that write
    sends to node 2 carries the configured brake controlword (quick stop, 0x0002)."""
    with rig(robot) as r:
        period = r.cfg.period_s
        log = EventLog(robot.joint_names)
        sup = SafetySupervisor(make_limits(robot, rom=robot.position_limits), period,
                               RuckigStopLaw(robot, period), log=log)
        words = record_controlwords(r, 2)
        cycles: list[JointCommand] = []

        def step() -> None:
            state = r.drv.read()
            verdict = sup.check(len(cycles), state)
            cmd = sup.limit(robot.gravity(state.q) if verdict.action is Action.CONTROL else None)
            r.drv.write(cmd)
            cycles.append(cmd)

        sup.fire(Event.ARM, "test")
        while sup.state is not RunState.HOLD:
            step()
        sup.fire(Event.START, "test")
        for _ in range(5):
            step()
        assert sup.state is RunState.RUNNING and not any(rec.kind == "fault" for rec in log.records)
        injected = len(cycles)
        drive = r.emu.by_id[2]
        statusword = drive.statusword
        drive.statusword = lambda: statusword() & ~(1 << 12)  # type: ignore[method-assign]
        for _ in range(3):
            step()
        faults = [rec for rec in log.records if rec.kind == "fault"]
        assert [(f.cause, f.cycle, f.reaction, f.joint) for f in faults] == [
            ("not_following", injected, "stop0", 1)], [f.message(robot.joint_names) for f in faults]
        assert "does not follow the command" in faults[0].message(robot.joint_names)
        assert [c.brake for c in cycles[injected - 1:]] == [False, True, True, True]
        assert words[2][injected - 1] != bytes([0x02, 0x00]) and words[2][injected] == bytes([0x02, 0x00])
