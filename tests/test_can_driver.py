"""CanMotorInterface against emulated drives on python-can's virtual bus: bring-up, modes, faults, monitoring."""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import can
import numpy as np
import pytest
from can_rig import Q0, Rig, Sniffer, relax_heartbeats, rig, virtual_config
from safety_rig import make_limits

from drivers.can_motor import objects as ob
from drivers.can_motor.bus_state import BusState
from drivers.can_motor.cia402 import Command, State
from drivers.can_motor.config import EStopConfig
from drivers.can_motor.emulator import EmulatedDrive, Fault
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.objects import NmtState
from exort.assembly.deploy_config import load_deploy
from exort.loop.stop_laws import RuckigStopLaw
from exort.model import RobotModel
from exort.operator_io.fault_reset import FaultResetInputs
from exort.paths import CONFIG_DIR
from hal.errors import CommTimeoutError, CommunicationError, ConfigError
from hal.interface import Lifecycle
from hal.types import CommandMode, JointCommand, JointStatus
from safety.state import Event, RunState
from safety.supervisor import SafetySupervisor

STALE, COMM_LOST, DRIVE_FAULT = JointStatus.STALE, JointStatus.COMM_LOST, JointStatus.DRIVE_FAULT
NOT_ENABLED, BRAKE = JointStatus.NOT_ENABLED, JointStatus.BRAKE_ENGAGED
VIRTUAL = CONFIG_DIR / "deploy" / "exo5_virtual.yaml"


def record_controlwords(r: Rig, *nodes: int) -> dict[int, list[bytes]]:
    """From now on, the controlword bytes of every RPDO the driver sends to ``nodes`` (the RPDO's first two)."""
    bus = r.drv.bus
    assert bus is not None
    send = bus.send
    words: dict[int, list[bytes]] = {node: [] for node in nodes}

    def recording_send(msg: can.Message, timeout: float | None = None) -> None:
        send(msg, timeout)
        if msg.arbitration_id - 0x200 in words:
            words[msg.arbitration_id - 0x200].append(bytes(msg.data[:2]))

    bus.send = recording_send  # type: ignore[method-assign]
    return words


def config_with(tmp_path: Path, **edits: str) -> Path:
    """The virtual deploy config with text replaced (``old=new`` pairs)."""
    text = VIRTUAL.read_text()
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "deploy.yaml"
    path.write_text(text)
    return path


def test_bring_up_reaches_operation_enabled_and_holds(robot: RobotModel) -> None:
    with rig(robot) as r:
        # activate() stops at SWITCHED ON: enable operation goes out with the first torque command
        assert set(r.drv.drive_states().values()) == {"SWITCHED ON"}
        assert r.emu.plant.brakes.all()
        state = r.run(100)  # gravity compensation through the CST torque path
        assert set(r.drv.drive_states().values()) == {"OPERATION ENABLED"}
        assert (state.status == 0).all()
        assert np.abs(state.q - Q0).max() < 0.02  # held (torque quantum 0.025 N·m)
        assert r.drv.stats.missed_tpdos == 0
        for d in r.emu.drives:
            assert d.state is State.OPERATION_ENABLED
            assert [e for e in d.events if e.startswith("transition")][:3] == [
                "transition 2: READY TO SWITCH ON", "transition 3: SWITCHED ON", "transition 4: OPERATION ENABLED"]


def test_a_fault_arising_during_the_enable_sequence_fails_activation_and_is_not_reset(robot: RobotModel) -> None:
    """Node 4 goes to FAULT (overcurrent) two SYNCs into the enable sequence: activation fails at the first
    statusword that shows it, naming the node and its EMCY, and bring-up sends no fault reset (a drive that
    faults on every enable must not keep the sequence going)."""
    with rig(robot, activate=False) as r:
        bus = r.drv.bus
        assert bus is not None
        send, syncs, injected_at = bus.send, [0], []

        def counting_send(msg: can.Message, timeout: float | None = None) -> None:
            send(msg, timeout)
            if msg.arbitration_id == 0x080:
                syncs[0] += 1
                if syncs[0] == 2:
                    r.emu.inject(4, "overcurrent")  # after this SYNC's TPDOs: the next one shows FAULT
                    injected_at.append(syncs[0])

        bus.send = counting_send  # type: ignore[method-assign]
        with pytest.raises(CommunicationError, match=(
                r"node 4 \(elbow_flexion\): bring-up step 4 \(enable\): the drive went to FAULT during the enable "
                r"sequence \(statusword 0x[0-9A-F]{4}\); bring-up does not reset a fault it saw arise; last EMCY "
                r"0x2310")) as caught:
            r.drv.activate()
        assert not isinstance(caught.value, CommTimeoutError)
        assert syncs[0] == injected_at[0] + 1  # seen at the next SYNC's statusword
        drive = r.emu.drives[3]
        assert drive.state is State.FAULT
        assert not any(e.startswith("transition 15") for e in drive.events)  # no fault reset sent


def test_a_fault_latched_before_bring_up_is_reset_once(robot: RobotModel) -> None:
    """A drive already in FAULT when activation starts (its cause gone) gets one fault reset and is enabled;
    with its cause still there the reset is refused and the enable step times out naming the EMCY."""
    with rig(robot, activate=False) as r:
        r.emu.inject(2, "overcurrent")
        r.emu.clear(2, "overcurrent")  # the fault stays latched in the drive
        r.drv.read()
        assert r.emu.drives[1].state is State.FAULT
        r.drv.activate()
        assert set(r.drv.drive_states().values()) == {"SWITCHED ON"}
        assert sum(e.startswith("transition 15") for e in r.emu.drives[1].events) == 1
    cfg = replace(virtual_config(), timeouts=replace(virtual_config().timeouts, enable_step=0.2))
    with rig(robot, cfg, activate=False) as r:
        r.emu.inject(2, "encoder")  # persists: the drive refuses the reset
        with pytest.raises(CommTimeoutError, match=r"node 2 \(shoulder_abduction\): bring-up step 4 \(enable\), "
                           r"transition 15 \(fault reset\): statusword 0x[0-9A-F]{4} still FAULT after 0\.2 s; "
                           r"last EMCY 0x7305"):
            r.drv.activate()


def test_inactive_drives_are_braked_and_flagged(robot: RobotModel) -> None:
    with rig(robot, activate=False) as r:
        state = r.drv.read()
        assert (state.status == NOT_ENABLED | BRAKE).all()
        with pytest.raises(Exception, match="activate"):
            r.drv.write(JointCommand(np.zeros(5)))


@pytest.mark.parametrize("mode", ["CSV", "CSP"])
def test_velocity_and_position_modes_use_the_drive_loops(robot: RobotModel, tmp_path: Path, mode: str) -> None:
    cfg = relax_heartbeats(load_deploy(config_with(tmp_path, **{"mode: CST": f"mode: {mode}"})).replace_bus(
        channel=f"modes-{mode}"))
    with rig(robot, cfg) as r:
        assert r.drv.command_mode is (CommandMode.VELOCITY if mode == "CSV" else CommandMode.POSITION)
        with pytest.raises(ValueError, match="torque"):
            r.drv.write(JointCommand(np.zeros(5)))
        if mode == "CSV":
            target = np.array([0.0, 0.0, 0.0, 0.3, 0.0])  # elbow at 0.3 rad/s, the others still
            state = r.run(150, JointCommand(target, CommandMode.VELOCITY))
            assert state.dq[3] == pytest.approx(0.3, abs=0.03)
            assert np.abs(state.dq[[0, 1, 2, 4]]).max() < 0.03  # the integrators hold gravity
        else:
            q = Q0.copy()
            for k in range(250):  # a 0.2 rad ramp on the elbow over 0.5 s, then hold
                q[3] = Q0[3] + 0.2 * min(1.0, k / 200)
                state = r.cycle(JointCommand(q.copy(), CommandMode.POSITION))
            state = r.run(150, JointCommand(q.copy(), CommandMode.POSITION))
            assert state.q[3] == pytest.approx(Q0[3] + 0.2, abs=0.01)
            assert np.abs(state.q - q).max() < 0.01


def test_heartbeat_loss_is_comm_lost_within_the_timeout(robot: RobotModel) -> None:
    cfg = virtual_config(strict_heartbeats=True)
    timeout = cfg.drives[2].heartbeat_timeout_ms / 1000.0
    with rig(robot, cfg, emulator_clock="wall", driver_clock="wall", deadline_s=None) as r:
        r.run(20, paced=True)
        r.emu.inject(3, "silent")
        silent_from = time.monotonic()
        flagged = False
        for _ in range(100):
            state = r.cycle()
            if state.status[2] & COMM_LOST:
                flagged = True
                break
            time.sleep(cfg.period_s)
        assert flagged, "heartbeat loss never flagged"
        last_hb = r.drv.heartbeat.watch[2].last_heartbeat  # the last heartbeat node 3 sent before falling silent
        # (an earlier loss-and-return can happen when a loaded machine stalls the emulator for > 60 ms)
        lost = [e for e in r.drv.events if e.kind == "heartbeat_lost" and e.node == 3 and e.t >= silent_from]
        assert len(lost) == 1
        # not before the timeout, and at the first cycle after it (one 2 ms cycle + scheduling slack)
        assert timeout < lost[0].t - last_hb <= timeout + 0.025
        assert lost[0].t - silent_from <= timeout + 0.025
        assert state.status[2] & STALE  # and its TPDOs are missing
        assert not (state.status[[0, 1, 3, 4]] & COMM_LOST).any()
        assert any(e.kind == "heartbeat_lost" and e.node == 3 for e in r.drv.events)
        r.emu.clear(3, "silent")  # back, so that the teardown's deactivate() can power it off


@pytest.mark.parametrize(("brake_command", "final"), [("quick_stop", State.SWITCH_ON_DISABLED),
                                                       ("disable_voltage", State.SWITCH_ON_DISABLED),
                                                       ("disable_operation", State.SWITCHED_ON)])
def test_emcy_drive_fault_then_the_configured_stop(robot: RobotModel, brake_command: str, final: State) -> None:
    cfg = replace(virtual_config(), brake_command=brake_command)
    with rig(robot, cfg) as r:
        r.run(10)
        r.emu.inject(4, "overcurrent")
        state = r.run(2)
        assert state.status[3] & DRIVE_FAULT and state.status[3] & BRAKE  # node 4 faulted, braked
        assert any(e.kind == "emcy" and "0x2310" in e.text for e in r.drv.events)
        # the supervisor's reaction to DRIVE_FAULT (stop category 0/1): JointCommand(brake=True)
        cycles = 0
        while not (r.cycle(JointCommand.torque_off(5)).status & BRAKE).all():
            cycles += 1
            assert cycles < 100, f"drives not braked: {r.drv.drive_states()}"
        others = [d for d in r.emu.drives if d.id != 4]
        assert all(d.state is final for d in others)
        assert r.emu.drives[3].state is State.FAULT
        if brake_command == "quick_stop":
            assert all("transition 11: QUICK STOP ACTIVE (0x605A option 2)" in d.events for d in others)


def test_disable_operation_powers_off_a_drive_in_quick_stop_active(robot: RobotModel) -> None:
    """With brake_command disable_operation, node 1 goes to QUICK STOP ACTIVE by itself (as by its 0x6007
    option 3 on losing the master, or on leaving NMT OPERATIONAL), where 0x605A option 6 keeps it after its
    ramp. CiA 402 leaves that state by transition 12 (disable voltage) or 16 (enable operation) only: the
    first brake cycle whose statusword shows it sends node 1 disable voltage (controlword 0x0000: bits 0-3
    and bit 1 clear) and the others disable operation (0x0007); node 1's power stage is off and its brake
    engaged after that one cycle, SWITCH ON DISABLED in the next cycle's state, and deactivate() finds every
    power stage off (0x0007, which a drive in QUICK STOP ACTIVE ignores, would leave it powered for ever)."""
    cfg = replace(virtual_config(quick_stop_option=6), brake_command="disable_operation")
    brake = JointCommand.torque_off(5)
    with rig(robot, cfg) as r:
        r.run(20)
        drive = r.emu.drives[0]
        r.emu.call(lambda: drive.apply_command(Command.QUICK_STOP))
        words = record_controlwords(r, 1, 2)
        r.cycle(brake)
        assert r.drv.drive_states()["shoulder_flexion"] == "QUICK STOP ACTIVE"  # the statusword this cycle read
        assert words == {1: [bytes([0x00, 0x00])], 2: [bytes([0x07, 0x00])]}
        assert "transition 12: SWITCH ON DISABLED" in drive.events
        assert drive.state is State.SWITCH_ON_DISABLED and not drive.power_on and r.emu.plant.brakes[0]
        state = r.cycle(brake)
        assert r.drv.drive_states()["shoulder_flexion"] == "SWITCH ON DISABLED"
        assert state.status[0] == NOT_ENABLED | BRAKE
        assert all(d.state is State.SWITCHED_ON for d in r.emu.drives[1:])  # disable operation, transition 5
        r.drv.deactivate()
        assert r.emu.plant.brakes.all()


def test_master_silent_makes_the_drives_quick_stop_by_0x6007(robot: RobotModel) -> None:
    cfg = virtual_config(strict_heartbeats=True)
    consumer = cfg.master.drive_consumer_ms / 1000.0
    with rig(robot, cfg, emulator_clock="wall", driver_clock="wall", deadline_s=None) as r:
        r.run(25, paced=True)
        last = time.monotonic()  # the control loop "dies": no SYNC, no heartbeat from here on
        time.sleep(consumer + 0.15)
        for d in r.emu.drives:
            assert "lost the master's heartbeat; 0x6007 option 3" in d.events
            assert "transition 11: QUICK STOP ACTIVE (0x605A option 2)" in d.events
            assert d.state in (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED)
        # every drive sent EMCY 0x8130 (heartbeat error); the driver sees them at its next read. That read's own
        # heartbeat ends the heartbeat error: each drive's EMCY reset follows, in this read or a later one
        r.drv.read()
        assert {e.node for e in r.drv.events if "0x8130" in e.text} == {1, 2, 3, 4, 5}
        time.sleep(0.3)
        assert all(d.state is State.SWITCH_ON_DISABLED for d in r.emu.drives)  # stopped, brakes on
        assert r.emu.plant.brakes.all()
        assert time.monotonic() - last > consumer
        # the loop is back: its heartbeat ends each drive's heartbeat error (EMCY reset), so an operator
        # reset is not refused for it; the drives stay off (out of operation: for the supervisor, while
        # in control, a drive fault) until the run is armed again
        for _ in range(500):  # the resets come with the first heartbeats: a few cycles, more on a loaded machine
            state = r.run(1, JointCommand.torque_off(5), paced=True)
            if not (state.status & (DRIVE_FAULT | STALE)).any():  # fresh TPDOs, every EMCY reset in
                break
        assert not (state.status & DRIVE_FAULT).any(), [e.text for e in r.drv.events]
        assert {e.node for e in r.drv.events if e.kind == "emcy_reset"} == {1, 2, 3, 4, 5}
        assert (state.status & NOT_ENABLED).all()
        assert all(d.state is State.SWITCH_ON_DISABLED for d in r.emu.drives)


def test_sdo_abort_is_a_clear_error(robot: RobotModel) -> None:
    with rig(robot, configure=False) as r:
        r.emu.drives[2].object_dictionary[0x6072].access_type = "ro"  # node 3 refuses max torque
        with pytest.raises(CommunicationError) as info:
            r.drv.configure()
        text = str(info.value)
        assert "node 3 (shoulder_rotation): bring-up step 2 (SDO configuration)" in text
        assert "0x6072:00 (max torque [‰])" in text
        assert "0x06010002" in text and "read only" in text


def test_missing_drive_is_a_timeout_naming_node_and_step(robot: RobotModel) -> None:
    cfg = virtual_config()
    drv = CanMotorInterface(replace(cfg, timeouts=replace(cfg.timeouts, boot=0.1)))
    with pytest.raises(CommTimeoutError, match=r"node 1 \(shoulder_flexion\): bring-up step 1 \(NMT reset "
                                               r"communication\): no boot-up message within 0.1 s"):
        drv.configure()
    drv.shutdown()


def test_joint_names_must_match_the_robot() -> None:
    with pytest.raises(ConfigError, match="differ"):
        CanMotorInterface(virtual_config(), ["a", "b", "c", "d", "e"])


def test_malformed_and_unknown_frames_are_counted_and_ignored(robot: RobotModel) -> None:
    with rig(robot) as r:
        r.run(5)
        other = can.Bus(interface="virtual", channel=r.cfg.bus.channel)
        junk = [
            can.Message(arbitration_id=0x181, data=b"\x01\x02\x03", is_extended_id=False),  # TPDO, wrong DLC
            can.Message(arbitration_id=0x083, data=b"\x10\x23\x03", is_extended_id=False),  # EMCY, wrong DLC
            can.Message(arbitration_id=0x701, data=b"", is_extended_id=False),  # heartbeat, DLC 0
            can.Message(arbitration_id=0x123, data=b"\xff", is_extended_id=False),  # unknown COB-ID
            can.Message(arbitration_id=0x000, data=b"\x01", is_extended_id=False),  # NMT, DLC 1
            can.Message(arbitration_id=0x000, data=b"\x55\x00", is_extended_id=False),  # NMT, bad command
            can.Message(arbitration_id=0x602, data=b"\x40\x00", is_extended_id=False),  # SDO, DLC 2
            can.Message(arbitration_id=0x202, data=b"\x0f", is_extended_id=False),  # RPDO, too short
            can.Message(arbitration_id=0x080, data=b"\x01\x02", is_extended_id=False),  # SYNC, DLC 2
            can.Message(arbitration_id=0x18FF1234, data=b"\x00", is_extended_id=True),  # 29-bit
        ]
        for m in junk:
            other.send(m)
        other.shutdown()
        state = r.run(10)
        assert (state.status == 0).all()  # nothing changed: node 2's RPDO junk ignored, no fault
        assert r.drv.stats.malformed == 3 and r.drv.stats.unknown >= 2
        assert r.emu.counters.malformed == 5 and r.emu.counters.unknown >= 2
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives)


def test_dropped_tpdos_mark_stale_for_exactly_those_cycles(robot: RobotModel) -> None:
    with rig(robot, deadline_s=0.05) as r:  # lockstep: a generous wall-clock deadline, so load cannot add misses
        r.run(5)
        r.emu.inject(5, "drop_tpdo", 3)
        flags = [int(r.cycle().status[4] & STALE) for _ in range(6)]
        assert flags == [STALE, STALE, STALE, 0, 0, 0]
        assert r.drv.stats.missed_tpdos == 3
        assert r.emu.counters.dropped_tpdos == 3


def test_delayed_tpdos_are_late_and_discarded(robot: RobotModel) -> None:
    # deadline < delay < the SYNC interval, with wide margins (a 60 ms cycle) so that a stall of this shared
    # machine does not move a frame across the deadline or past the next SYNC
    period, deadline, delay = 0.050, 0.010, 0.020
    with rig(robot, emulator_clock="wall", driver_clock="wall", deadline_s=deadline) as r:
        r.run(10, paced=True)
        r.emu.inject(1, "delay_tpdo", delay)
        states = []
        for _ in range(15):
            states.append(r.cycle())
            time.sleep(period)
        # late ones are discarded: stale every cycle, except where a stall of the machine pushed a delayed frame
        # past the next SYNC (a CANopen TPDO carries no sequence number; see the module docstring of master)
        assert sum(bool(s.status[0] & STALE) for s in states[1:]) >= 12
        assert r.drv.stats.late_tpdos >= 10
        # the other drives stay fresh (a stall of this shared machine beyond the 6 ms deadline can cost one
        # of them a cycle now and then, which is why this is not "never")
        assert sum(bool(s.status[1] & STALE) for s in states[1:]) <= 3
        r.emu.clear(1, "delay_tpdo")
        after = []
        for _ in range(14):
            time.sleep(period)
            after.append(r.cycle())
        # fresh again: from stale in ≥ 12 of 14 cycles to the undisturbed drives' own rate (≤ 3 of 14, above)
        assert sum(bool(s.status[0] & STALE) for s in after) <= 3


def test_bus_off_error_frame_is_comm_lost_on_every_joint(robot: RobotModel) -> None:
    with rig(robot) as r:
        r.run(5)
        other = can.Bus(interface="virtual", channel=r.cfg.bus.channel)
        other.send(can.Message(arbitration_id=0x004, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0]), is_error_frame=True))
        state = r.run(1)
        assert r.drv.bus_monitor.state.name == "PASSIVE"
        assert not (r.drv.read().status & COMM_LOST).any()
        other.send(can.Message(arbitration_id=0x040, data=bytes(8), is_error_frame=True))  # CAN_ERR_BUSOFF
        r.drv.write(JointCommand(robot.gravity(state.q)))
        state = r.cycle()
        assert (state.status & COMM_LOST).all()
        assert r.drv.summary()["worst_bus_state"] == "BUS_OFF"
        other.send(can.Message(arbitration_id=0x100, data=bytes(8), is_error_frame=True))  # CAN_ERR_RESTARTED
        other.shutdown()
        assert not (r.cycle().status & COMM_LOST).any()


def test_a_lost_interface_is_comm_lost_on_every_joint_not_an_exception(robot: RobotModel) -> None:
    """SocketCAN's receive raises ``CanOperationError`` once the interface is down (``ip link set can0 down``)
    or gone (an adapter unplugged). read() returns, with every joint COMM_LOST (the controller taken to be
    bus-off) and STALE in the state of the cycle whose receive raised and in every one after it; no exception
    leaves the real-time path. shutdown() then cannot see a power stage go off: its deactivate raises
    ``CommTimeoutError``, an HalError, which ``exort run``'s teardown catches and reports after closing the
    log, the record and telemetry (a ``CanOperationError`` would escape it)."""
    brake = JointCommand.torque_off(5)
    with rig(robot) as r:
        r.run(5)
        bus = r.drv.bus
        assert bus is not None

        def network_down(timeout: float | None) -> tuple[can.Message | None, bool]:  # as python-can's socketcan
            raise can.CanOperationError("Failed to receive: Network is down", 100)

        bus._recv_internal = network_down  # type: ignore[method-assign]
        for _ in range(3):
            state = r.drv.read()
            assert (state.status & COMM_LOST).all() and (state.status & STALE).all()
            r.drv.write(brake)
        assert r.drv.bus_monitor.state is BusState.BUS_OFF
        assert r.drv.stats.receive_failures == 3  # one per read: it stops receiving for the cycle
        assert [e.text for e in r.drv.events if e.kind == "bus"] == [
            "CAN receive failed (Failed to receive: Network is down [Error Code 100]): ACTIVE -> BUS_OFF"]
        with pytest.raises(CommTimeoutError, match=r"no statusword, last OPERATION ENABLED.*the CAN controller is "
                                                   r"BUS_OFF"):
            r.drv.shutdown()
        assert r.drv.lifecycle is Lifecycle.FINALIZED


def test_drive_bus_off_goes_silent_then_reports_recovery(robot: RobotModel) -> None:
    with rig(robot, deadline_s=0.01) as r:
        r.run(5)
        r.emu.inject(2, Fault.BUS_OFF)
        assert r.cycle().status[1] & STALE
        r.emu.clear(2, Fault.BUS_OFF)
        r.run(3)
        assert any("0x8140" in e.text for e in r.drv.events)  # EMCY recovered from bus-off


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
    cfg = relax_heartbeats(load_deploy(config_with(tmp_path, **{"mode: CST": "mode: CSP"})).replace_bus(
        channel="follow"))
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


@pytest.mark.parametrize("words", [(0x06, 0x07, 0x0F), (0x06, 0x07, 0x0F, 0x02)],
                         ids=["operation_enabled", "quick_stop_active"])
def test_activation_never_enables_operation(robot: RobotModel, words: tuple[int, ...]) -> None:
    """Bring-up stops at SWITCHED ON so that the brake is released only with the first command. A drive
    found OPERATION ENABLED (brake released, the bring-up's hold target: zero torque in CST) is taken to
    SWITCHED ON by disable operation (transition 5), and one in QUICK STOP ACTIVE that 0x605A option 6 keeps
    there by disable voltage (12), never by enable operation (16), which would release its brake with a zero
    torque; nor is a drive in OPERATION ENABLED taken as done."""
    cfg = virtual_config(quick_stop_option=6)
    with rig(robot, cfg, activate=False) as r:
        drive = r.emu.drives[2]
        r.emu.call(lambda: [drive.write_value(0x6040, 0, w) for w in words])  # e.g. another tool's SDO writes
        r.drv.read()
        assert r.drv.drive_states()["shoulder_rotation"] != "SWITCH ON DISABLED"
        drive.events.clear()
        r.drv.activate()
        assert set(r.drv.drive_states().values()) == {"SWITCHED ON"}
        assert drive.state is State.SWITCHED_ON
        assert not any("OPERATION ENABLED" in e for e in drive.events)
        assert r.emu.plant.brakes.all()


def test_a_drive_that_keeps_falling_back_times_the_enable_step_out(robot: RobotModel) -> None:
    """Node 3 drops back to SWITCH ON DISABLED whenever it is switched on (as a drive whose DC link collapses
    when its power stage comes on): the statusword changes every cycle, READY TO SWITCH ON, SWITCH ON
    DISABLED, ..., without getting anywhere. The step's timer restarts only in a state not seen before in this
    activation, so activation times out naming the node (a timer restarted at every change would never let
    activate() return). The guard stops a hung activation after many times the SYNCs it can take."""
    cfg = virtual_config()
    cfg = replace(cfg, timeouts=replace(cfg.timeouts, enable_step=0.1))
    step_cycles = round(cfg.timeouts.enable_step / cfg.period_s)
    guard = 10 * (len(State) + 1) * step_cycles
    with rig(robot, cfg, activate=False) as r:
        drive = r.emu.drives[2]
        enter = drive._enter

        def falls_back(t: object) -> None:
            enter(t)  # type: ignore[arg-type]
            if drive.state is State.SWITCHED_ON:
                drive.state = State.SWITCH_ON_DISABLED

        drive._enter = falls_back  # type: ignore[method-assign]
        bus = r.drv.bus
        assert bus is not None
        send, syncs = bus.send, [0]

        def counting_send(msg: can.Message, timeout: float | None = None) -> None:
            send(msg, timeout)
            if msg.arbitration_id == 0x080:
                syncs[0] += 1
                assert syncs[0] < guard, "activate() did not time out"

        bus.send = counting_send  # type: ignore[method-assign]
        with pytest.raises(CommTimeoutError, match=r"node 3 \(shoulder_rotation\): bring-up step 4 \(enable\)"):
            r.drv.activate()
        assert sum(e == "transition 2: READY TO SWITCH ON" for e in drive.events) > 2  # it did keep changing


def test_deactivate_that_cannot_power_a_drive_off_says_so(robot: RobotModel) -> None:
    """deactivate() promises torque off with brakes. Node 5 stops acting on its controlword while OPERATION
    ENABLED: once the wait is over, deactivate() raises naming it and its state (and records the event)
    instead of returning as if every brake were engaged."""
    with rig(robot) as r:
        r.run(10)
        drive = r.emu.drives[4]
        on_controlword = drive.on_controlword
        drive.on_controlword = lambda word: None  # type: ignore[method-assign,assignment]
        try:
            with pytest.raises(CommTimeoutError, match=r"node 5 \(forearm_pronation\) OPERATION ENABLED") as caught:
                r.drv.deactivate()
            assert "node 4" not in str(caught.value) and "no statusword" not in str(caught.value)
            assert any(e.kind == "deactivate_failed" and "node 5" in e.text for e in r.drv.events)
        finally:
            drive.on_controlword = on_controlword  # type: ignore[method-assign]
        r.drv.deactivate()  # it follows again: every power stage off
        assert r.emu.plant.brakes.all()


def test_a_statusword_no_state_has_gets_disable_voltage(robot: RobotModel) -> None:
    """Node 3, OPERATION ENABLED, sends a statusword that no CiA-402 state has (0x0201: bit 0 ready to switch on
    without bit 5 quick stop, remote bit 9; a corrupted frame or a drive bug): from the write after the read
    that decodes it, under torque commands, its RPDO carries disable voltage (controlword 0x0000: bits 0-3
    clear, bit 1 voltage off), every cycle, and it is flagged NOT_ENABLED and BRAKE_ENGAGED; the drive itself
    goes to SWITCH ON DISABLED (transition 9) and engages its brake. The other drives stay enabled; an unknown
    state is never answered with enable operation (0x000F)."""
    with rig(robot) as r:
        r.run(10)
        drive = r.emu.by_id[3]
        assert drive.state is State.OPERATION_ENABLED
        words = record_controlwords(r, 3)
        drive.statusword = lambda: 0x0201  # type: ignore[method-assign]  # in the next SYNC's TPDO
        for _ in range(5):
            state = r.cycle()  # gravity compensation (torque)
            assert r.drv.drive_states()["shoulder_rotation"] == "unknown"
            assert state.status[2] & (NOT_ENABLED | BRAKE) == NOT_ENABLED | BRAKE
        assert words[3] == [bytes([0x00, 0x00])] * 5
        assert drive.state is State.SWITCH_ON_DISABLED and not drive.power_on and r.emu.plant.brakes[2]
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives if d.id != 3)


def test_a_bus_off_from_failed_sends_ends_with_the_next_fresh_tpdos(robot: RobotModel) -> None:
    """A burst of failed sends (``ENOBUFS``: a full transmit queue) over two cycles: from the third failure the
    controller is taken to be bus-off, and the read of the second cycle (its SYNC failed too: no TPDOs) has every
    joint COMM_LOST and STALE. Sends that succeed again (the next write's RPDOs) do not end it: the kernel queues
    frames even while bus-off. The next read's TPDOs, the drives' answer to its SYNC, do: that read's state is
    clean and the operator's reset can go through (were only a SocketCAN restart error frame to end it, every
    joint would stay COMM_LOST for good). A bus-off the controller reports is not ended by frames
    (``test_bus_off_error_frame_is_comm_lost_on_every_joint``)."""
    with rig(robot) as r:
        r.run(5)
        bus = r.drv.bus
        assert bus is not None
        send, failing = bus.send, [True]

        def full_queue(msg: can.Message, timeout: float | None = None) -> None:
            if failing[0]:
                raise can.CanOperationError("Failed to transmit: No buffer space available", 105)
            send(msg, timeout)

        bus.send = full_queue  # type: ignore[method-assign]
        r.cycle()  # SYNC and RPDOs fail: bus-off from the third failed send on
        assert r.drv.bus_monitor.state is BusState.BUS_OFF
        state = r.cycle()
        assert (state.status & COMM_LOST).all() and (state.status & STALE).all()
        failing[0] = False
        r.drv.write(JointCommand(robot.gravity(state.q)))  # the RPDOs go out
        assert r.drv.bus_monitor.state is BusState.BUS_OFF
        state = r.drv.read()  # its SYNC goes out, the TPDOs come in
        assert r.drv.bus_monitor.state is BusState.ACTIVE and (state.status == 0).all(), state.status
        assert [e.text for e in r.drv.events if e.kind == "bus"] == [
            "CAN sends failing: BUS_OFF", "TPDOs received again: BUS_OFF -> ACTIVE"]
        r.drv.write(JointCommand(robot.gravity(state.q)))
        assert (r.run(10).status == 0).all()


def test_bus_monitor_ends_only_a_bus_off_inferred_from_sends_on_received_frames() -> None:
    """BusMonitor alone: a bus-off inferred from failed sends goes back to the state before it (PASSIVE here)
    on received frames, not on a successful send; one reported by an error frame or implied by a failed receive
    is not ended by frames, nor is one reported while the sends were failing."""
    from drivers.can_motor.bus_state import CAN_ERR_BUSOFF, CAN_ERR_CRTL, CRTL_TX_PASSIVE, BusMonitor

    m = BusMonitor()
    m.on_error_frame(CAN_ERR_CRTL, bytes([0, CRTL_TX_PASSIVE]))
    for _ in range(3):
        m.on_send(False)
    m.on_send(True)
    assert m.state is BusState.BUS_OFF
    assert m.on_frames_received() and m.state is BusState.PASSIVE and m.worst is BusState.BUS_OFF
    assert not m.on_frames_received()
    reports: list[Callable[[BusMonitor], object]] = [lambda b: b.on_error_frame(CAN_ERR_BUSOFF, bytes(8)),
                                                     BusMonitor.on_receive_failed]
    for report in reports:
        for sends_first in (True, False):
            m = BusMonitor()
            if not sends_first:
                report(m)
            for _ in range(3):
                m.on_send(False)
            if sends_first:
                report(m)
            assert not m.on_frames_received() and m.state is BusState.BUS_OFF


DEVICE_TYPE = (bytes([0x00, 0x10, 0x00]), "reading 0x1000:00 (device type)")  # the object in an SDO frame's bytes 1-3
MAX_TORQUE = (bytes([0x72, 0x60, 0x00]), "writing 0x6072:00 (max torque [‰])")


@pytest.mark.parametrize(("obj", "change", "error", "text"), [
    (DEVICE_TYPE, lambda d: bytes([0x20]) + d[1:], CommunicationError, "SDO protocol error: Unexpected response 0x20"),
    (DEVICE_TYPE, lambda d: d[:1] + bytes([0x01, 0x10]) + d[3:], CommunicationError,
     "SDO protocol error: Node returned a value for 0x1001:00 instead, maybe there is another SDO client "
     "communicating on the same SDO channel?"),
    (MAX_TORQUE, lambda d: bytes([0x20]) + d[1:], CommunicationError, "SDO protocol error: Unexpected response 0x20"),
    (MAX_TORQUE, lambda d: None, CommTimeoutError, "no SDO response within 0.05 s"),
], ids=["upload_unexpected_specifier", "upload_another_index", "download_unexpected_specifier", "no_response"])
def test_an_sdo_protocol_error_is_not_a_timeout(robot: RobotModel, obj: tuple[bytes, str],
                                                change: Callable[[bytes], bytes | None],
                                                error: type[CommunicationError], text: str) -> None:
    """Node 3 answers the upload of 0x1000:00 (device type, response scs 2) or the download of 0x6072:00 (max
    torque, response scs 3) with the response changed: another command specifier (scs 1, 0x20), another
    object's index (as when a second client shares the SDO channel), or no response at all. Only the last is a
    timeout (``CommTimeoutError``, a ``TimeoutError``); the others are protocol errors (``CommunicationError``)
    with canopen's text, naming the node, the step and the object: a wrong answer that came at once is not
    "no SDO response within 0.05 s"."""
    echo, what = obj
    cfg = virtual_config()
    with rig(robot, replace(cfg, timeouts=replace(cfg.timeouts, sdo=0.05)), configure=False) as r:
        emu = r.emu

        class Answers:  # the SDO server's transmit path (canopen calls network.send_message)
            def send_message(self, can_id: int, data: bytes | bytearray) -> None:
                frame = bytes(data)
                out = change(frame) if frame[1:4] == echo else frame
                if out is not None:
                    emu.send_message(can_id, out)

        r.emu.by_id[3].sdo.network = Answers()  # type: ignore[assignment]
        with pytest.raises(CommunicationError) as info:
            r.drv.configure()
        assert type(info.value) is error and isinstance(info.value, TimeoutError) is (error is CommTimeoutError)
        assert str(info.value) == (f"{cfg.source}: node 3 (shoulder_rotation): bring-up step 2 (SDO configuration): "
                                   f"{what}: {text}")


def test_a_drive_back_from_bus_off_resets_its_emcy(robot: RobotModel) -> None:
    """Node 2 goes bus-off and comes back: it sends EMCY 0x8140 (recovered from bus-off, error register 0x10,
    communication) and then the error reset, EMCY 0x0000 with the error register clear (CiA 301), on COB-ID
    0x082, in that order. The read that gets them leaves node 2 without DRIVE_FAULT, and the cycles after it
    are clean. With a drive fault still latched (over-current before the bus-off) the reset keeps its error
    register bits (0x03: generic, current) and node 2 stays DRIVE_FAULT (without the reset after 0x8140 the
    master would keep node 2 DRIVE_FAULT for good)."""
    with rig(robot, deadline_s=0.01) as r:
        r.run(5)
        sniffer = Sniffer(r.cfg)
        r.emu.inject(2, Fault.BUS_OFF)
        r.run(3)
        r.emu.clear(2, Fault.BUS_OFF)
        state = r.cycle()
        assert not state.status[1] & DRIVE_FAULT, state.status
        assert sniffer.with_id(ob.emcy_cob(2)) == [bytes([0x40, 0x81, 0x10, 0, 0, 0, 0, 0]), bytes(8)]
        assert [e.kind for e in r.drv.events if e.node == 2] == ["emcy", "emcy_reset"]
        assert (r.run(10).status == 0).all()
        sniffer.stop()
    with rig(robot, deadline_s=0.01) as r:
        r.run(5)
        r.emu.inject(2, "overcurrent")
        r.emu.inject(2, Fault.BUS_OFF)
        r.run(3)
        sniffer = Sniffer(r.cfg)
        r.emu.clear(2, Fault.BUS_OFF)
        state = r.run(3, JointCommand.torque_off(5))
        assert sniffer.with_id(ob.emcy_cob(2)) == [bytes([0x40, 0x81, 0x10, 0, 0, 0, 0, 0]),
                                                   bytes([0, 0, 0x03, 0, 0, 0, 0, 0])]
        assert state.status[1] & DRIVE_FAULT
        sniffer.stop()


def test_a_synchronous_rpdos_controlword_and_target_take_effect_together_at_the_next_sync(robot: RobotModel) -> None:
    """With synchronous RPDOs (transmission type 1) CiA 301 actuates the received data at the next SYNC: the
    emulated drive acts on the controlword there too, with the target, so enable operation (the first torque
    command after activate()) and its torque take effect in the same period. Per plant period of the elbow
    drive (the emulator on the SYNC clock): the period before that SYNC is still SWITCHED ON (brake on, no
    torque), every period from it is OPERATION ENABLED with the commanded target. The SYNC's own TPDO is
    sampled before the data takes effect, so the master sees OPERATION ENABLED one read later. A controlword
    acted on at receipt would give one period OPERATION ENABLED, brake released, with the zero hold target."""
    cfg = virtual_config()
    cfg = replace(cfg, drives=tuple(replace(d, rpdos=tuple(replace(p, transmission_type=1) for p in d.rpdos))
                                    for d in cfg.drives))
    with rig(robot, cfg) as r:
        drive = r.emu.by_id[4]
        advance = r.emu._advance
        periods: list[tuple[State, int]] = []

        def recording_advance(duration: float) -> None:
            periods.append((drive.state, drive.target_applied[ob.TARGET_TORQUE]))
            advance(duration)

        r.emu._advance = recording_advance  # type: ignore[method-assign]
        state = r.drv.read()
        command = JointCommand(robot.gravity(state.q))
        seen = []
        for _ in range(3):
            r.drv.write(command)
            seen.append(r.drv.read())
        target = int(r.drv.cyclic.target_int[3])  # the elbow's target torque in the RPDO [‰], the same every cycle
        assert target > 100
        # the initial read's SYNC, then one period per write: the first write's RPDO acts at the next SYNC
        assert periods == [(State.SWITCHED_ON, 0), (State.SWITCHED_ON, 0)] + [(State.OPERATION_ENABLED, target)] * 2
        assert [bool(s.status[3] & NOT_ENABLED) for s in seen] == [True, False, False]
