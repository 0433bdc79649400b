"""CanMotorInterface against emulated drives (python-can virtual bus): heartbeats, EMCY, frames, bus-off."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import can
import pytest
from can_rig import Sniffer, record_controlwords, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.bus_state import BusState
from drivers.can_motor.cia402 import Command, State
from drivers.can_motor.emulator import Fault
from exort.model import RobotModel
from hal.errors import CommTimeoutError
from hal.interface import Lifecycle
from hal.types import JointCommand, JointStatus

STALE, COMM_LOST, DRIVE_FAULT = JointStatus.STALE, JointStatus.COMM_LOST, JointStatus.DRIVE_FAULT
NOT_ENABLED, BRAKE = JointStatus.NOT_ENABLED, JointStatus.BRAKE_ENGAGED
NOT_FOLLOWING = JointStatus.NOT_FOLLOWING


def test_heartbeat_loss_is_comm_lost_within_the_timeout(robot: RobotModel) -> None:
    """Node 3 falls silent: the first read after its heartbeat timeout (simulated time) flags COMM_LOST, one
    "heartbeat_lost" event, never earlier, and at most one cycle later; the other drives stay fresh."""
    cfg = virtual_config()
    timeout, period = cfg.drives[2].heartbeat_timeout_ms / 1000.0, cfg.period_s
    with rig(robot, cfg, emulator_clock="wall") as r:
        r.run(20)
        r.emu.inject(3, "silent")
        last_hb = r.drv.heartbeat.watch[2].last_heartbeat  # the last heartbeat node 3 sent before falling silent
        reads = []
        while not (reads[-1].status[2] & COMM_LOST if reads else False):
            reads.append(r.cycle())
            assert len(reads) < 2 * timeout / period, "heartbeat loss never flagged"
        lost = [e for e in r.drv.events if e.kind == "heartbeat_lost"]
        assert [e.node for e in lost] == [3]
        assert timeout < lost[0].t - last_hb <= timeout + period  # not before the timeout, at the first read after
        assert all(s.status[2] & STALE for s in reads)  # its TPDOs are missing from the first cycle on
        assert not any(s.status[2] & COMM_LOST for s in reads[:-1])
        assert not any((s.status[[0, 1, 3, 4]] & (COMM_LOST | STALE)).any() for s in reads)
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
    """The control loop "dies" (no SYNC, no heartbeat): every drive reacts by its 0x6007 option 3 (quick stop)
    exactly when its consumer time (0x1016) has passed since the master's last heartbeat, not before; it
    sends EMCY 0x8130, ramps to SWITCH ON DISABLED with its brake on, and resets the EMCY when the loop's
    heartbeat is back."""
    cfg = virtual_config()
    consumer = cfg.master.drive_consumer_ms / 1000.0
    with rig(robot, cfg, emulator_clock="wall") as r:
        r.run(25)
        last_beat = r.emu.drives[0].master_seen  # the drives' record of the master's last heartbeat
        assert all(d.master_seen == last_beat for d in r.emu.drives)
        r.time.sleep(last_beat + consumer - r.time.now() - 1e-4)
        assert not any("lost the master's heartbeat; 0x6007 option 3" in d.events for d in r.emu.drives)
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives)
        r.time.sleep(2e-4)
        for d in r.emu.drives:
            assert "lost the master's heartbeat; 0x6007 option 3" in d.events
            assert "transition 11: QUICK STOP ACTIVE (0x605A option 2)" in d.events
        r.time.sleep(0.15)
        assert all(d.state in (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED) for d in r.emu.drives)
        # every drive sent EMCY 0x8130 (heartbeat error); the driver sees them at its next read. That read's own
        # heartbeat ends the heartbeat error: each drive's EMCY reset follows, in this read or a later one
        r.drv.read()
        assert {e.node for e in r.drv.events if "0x8130" in e.text} == {1, 2, 3, 4, 5}
        r.time.sleep(0.3)
        assert all(d.state is State.SWITCH_ON_DISABLED for d in r.emu.drives)  # stopped, brakes on
        assert r.emu.plant.brakes.all()
        # the loop is back: its heartbeat ends each drive's heartbeat error (EMCY reset), so an operator reset is
        # not refused for it; the drives stay off (out of operation: for the supervisor, while in control, a
        # drive fault) until the run is armed again
        state = r.run(3, JointCommand.torque_off(5))
        assert not (state.status & (DRIVE_FAULT | STALE)).any(), [e.text for e in r.drv.events]
        assert {e.node for e in r.drv.events if e.kind == "emcy_reset"} == {1, 2, 3, 4, 5}
        assert (state.status & NOT_ENABLED).all()
        assert all(d.state is State.SWITCH_ON_DISABLED for d in r.emu.drives)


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
    """Node 1's TPDOs delayed past the deadline but within the period: each is late, discarded (counted in
    ``late_tpdos``) and node 1 STALE in every cycle, the others never; fresh from the first cycle after the
    delay is cleared."""
    cfg = virtual_config()
    period = cfg.period_s
    deadline = cfg.timeouts.tpdo_deadline * period
    delay = (deadline + period) / 2  # deadline < delay < period
    per_cycle = len(cfg.drives[0].tpdos)
    with rig(robot, cfg) as r:
        r.run(10)
        r.emu.inject(1, "delay_tpdo", delay)
        states = [r.cycle() for _ in range(15)]
        assert all(s.status[0] & STALE for s in states)
        assert not any((s.status[1:] & STALE).any() for s in states)
        r.emu.clear(1, "delay_tpdo")
        after = [r.cycle() for _ in range(14)]
        assert not any((s.status & STALE).any() for s in after)
        assert r.drv.stats.late_tpdos == 15 * per_cycle  # the 15th cycle's found late before the next SYNC
        assert r.drv.stats.missed_tpdos == 15 * per_cycle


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
        advance = r.emu.stepper.advance
        periods: list[tuple[State, int]] = []

        def recording_advance(duration: float) -> None:
            periods.append((drive.state, drive.target_applied[ob.TARGET_TORQUE]))
            advance(duration)

        r.emu.stepper.advance = recording_advance  # type: ignore[method-assign]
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


def test_a_drive_that_stops_following_in_cst_is_flagged_not_following(robot: RobotModel) -> None:
    """In CST, OPERATION ENABLED, node 2's statusword loses bit 12 (drive follows the command value): that very
    read flags NOT_FOLLOWING (not DRIVE_FAULT) on node 2 alone, with one "not_following" event naming the bit;
    the flag ends with the read that shows the bit again. Bit 4 (voltage enabled) lost is the same."""
    with rig(robot) as r:
        r.run(5)
        drive = r.emu.by_id[2]
        statusword = drive.statusword
        for lost, name in ((1 << 12, "bit 12 (drive follows the command value)"), (1 << 4, "bit 4 (voltage enabled)")):
            drive.statusword = lambda lost=lost: statusword() & ~lost  # type: ignore[method-assign]
            flagged = [r.cycle() for _ in range(3)]
            assert all(s.status[1] == NOT_FOLLOWING and not s.status[[0, 2, 3, 4]].any() for s in flagged)
            events = [e for e in r.drv.events if e.kind == "not_following"]
            assert len(events) == 1 and events[0].node == 2 and name in events[0].text
            r.drv.events.clear()
            drive.statusword = statusword  # type: ignore[method-assign]
            assert not r.run(2).status.any()
