"""CanMotorInterface against emulated drives (python-can virtual bus): bring-up, modes, enable and disable."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import can
import numpy as np
import pytest
from can_rig import Q0, Sniffer, config_with, record_controlwords, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.objects import NmtState
from exort.assembly.deploy_config import load_deploy
from exort.model import RobotModel
from hal.errors import CommTimeoutError, CommunicationError, ConfigError
from hal.types import CommandMode, JointCommand, JointStatus

STALE, COMM_LOST, DRIVE_FAULT = JointStatus.STALE, JointStatus.COMM_LOST, JointStatus.DRIVE_FAULT
NOT_ENABLED, BRAKE = JointStatus.NOT_ENABLED, JointStatus.BRAKE_ENGAGED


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
    cfg = load_deploy(config_with(tmp_path, **{"mode: CST": f"mode: {mode}"})).replace_bus(channel=f"modes-{mode}")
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


def test_sdo_abort_is_a_clear_error(robot: RobotModel) -> None:
    with rig(robot, configure=False) as r:
        r.emu.drives[2].object_dictionary[0x6072].access_type = "ro"  # node 3 refuses max torque
        with pytest.raises(CommunicationError) as info:
            r.drv.configure()
        text = str(info.value)
        assert "node 3 (shoulder_rotation): bring-up step 2 (SDO configuration)" in text
        assert "0x6072:00 (max torque [‰])" in text
        assert "0x06010002" in text and "read only" in text


def test_adapter_stamps_on_a_clock_of_its_own_do_not_make_tpdos_late(robot: RobotModel) -> None:
    """gs_usb, Kvaser and IXXAT stamp frames on their own clocks (seconds since the adapter powered up, not
    the epoch, nor the host's monotonic clock): bring-up reaches OPERATION ENABLED and no TPDO is late,
    because the master judges each TPDO by its own receive time."""
    with rig(robot, configure=False) as r:
        bus = r.drv.bus
        assert bus is not None
        recv = bus.recv

        def adapter_stamped(timeout: float | None = None) -> can.Message | None:
            msg = recv(timeout)
            if msg is not None:
                msg.timestamp = r.time.now() - 990.0  # the adapter's clock: ~10 s since its power-up
            return msg

        bus.recv = adapter_stamped  # type: ignore[method-assign]
        r.drv.configure()
        r.drv.activate()
        state = r.run(20)
        assert (state.status == 0).all(), state.status
        assert r.drv.stats.late_tpdos == 0 and r.drv.stats.missed_tpdos == 0
        assert all(d.state is State.OPERATION_ENABLED for d in r.emu.drives)


def test_no_tpdo_in_the_enable_sequence_is_its_own_message(robot: RobotModel) -> None:
    """A drive whose TPDOs never come (all dropped) fails the enable step saying so, not as a drive stuck in
    a state it never reported."""
    with rig(robot, activate=False) as r:
        r.emu.inject(3, "drop_tpdo", 0)  # for ever
        with pytest.raises(CommTimeoutError, match=r"node 3 \(shoulder_rotation\): bring-up step 4 \(enable\): no "
                                                   r"TPDO within the deadline after any SYNC for 0.25 s"):
            r.drv.activate()
        r.emu.clear(3, "drop_tpdo")


def test_a_drive_that_keeps_its_mode_is_refused_naming_both_modes(robot: RobotModel) -> None:
    """Node 4 takes the 0x6060 write but its 0x6061 (modes of operation display) stays at its power-on
    mode: bring-up refuses it in step 2, before NMT start (no drive is OPERATIONAL, none enabled)."""
    with rig(robot, configure=False) as r:
        drive = r.emu.by_id[4]
        write_value = drive.write_value

        def keeps_its_mode(index: int, subindex: int, value: object) -> None:
            shown = drive.values[(ob.MODES_DISPLAY, 0)]
            write_value(index, subindex, value)  # type: ignore[arg-type]
            drive.values[(ob.MODES_DISPLAY, 0)] = shown

        drive.write_value = keeps_its_mode  # type: ignore[method-assign]
        shown = int(drive.values[(ob.MODES_DISPLAY, 0)])
        with pytest.raises(CommunicationError, match=(
                rf"node 4 \(elbow_flexion\): bring-up step 2 \(SDO configuration\): 0x6061 \(modes of operation "
                rf"display\) reads {shown} .* after 0x6060 = 10 \(CST\): the drive did not change its mode")):
            r.drv.configure()
        assert all(d.nmt is not NmtState.OPERATIONAL for d in r.emu.drives)


def test_cst_bring_up_needs_no_following_error_window(robot: RobotModel) -> None:
    """A torque drive without 0x6065 (a position loop's object) comes up in CST: bring-up never asks for it."""
    with rig(robot, configure=False) as r:
        sniffer = Sniffer(r.cfg)
        for d in r.emu.drives:
            del d.object_dictionary[ob.FOLLOWING_ERROR_WINDOW]
        r.drv.configure()
        r.drv.activate()
        assert (r.run(5).status == 0).all()
        requests = [bytes(m.data) for m in sniffer.collect() if 0x601 <= m.arbitration_id <= 0x67F]
        sniffer.stop()
        assert requests and not [q for q in requests if q[1:3] == bytes([0x65, 0x60])]


def test_read_only_motor_data_is_read_not_written(robot: RobotModel) -> None:
    """Drives whose motor data (0x6075, 0x6076) is read-only come up: bring-up reads 0x6076 and writes neither
    unless the config says ``write_motor_data``."""
    with rig(robot, configure=False) as r:
        sniffer = Sniffer(r.cfg)
        for d in r.emu.drives:
            for index in (ob.RATED_CURRENT, ob.RATED_TORQUE):
                d.object_dictionary[index].access_type = "ro"
        r.drv.configure()
        r.drv.activate()
        assert (r.run(5).status == 0).all()
        requests = [bytes(m.data) for m in sniffer.collect() if 0x601 <= m.arbitration_id <= 0x67F]
        sniffer.stop()
        motor_data = [bytes([0x75, 0x60]), bytes([0x76, 0x60])]
        assert not [q for q in requests if q[1:3] in motor_data and q[0] & 0xE0 == 0x20]  # no download (ccs 1)
        assert len([q for q in requests if q[:3] == bytes([0x40, 0x76, 0x60])]) == len(r.cfg.drives)  # uploads


def test_motor_data_other_than_the_config_says_is_refused(robot: RobotModel) -> None:
    """A drive whose 0x6076 differs from the config's rated_torque is refused naming both values; with
    ``write_motor_data`` the config's values are written (CiA 301 expedited download, 4 bytes: 0x23)."""
    with rig(robot, configure=False) as r:
        r.emu.by_id[2].values[(ob.RATED_TORQUE, 0)] = 180
        with pytest.raises(CommunicationError, match=r"node 2 \(shoulder_abduction\): .* 0x6076 \(motor rated "
                                                     r"torque\) reads 180 mN·m, but the deploy config's rated_torque "
                                                     r"is 0.25 N·m \(250 mN·m\)"):
            r.drv.configure()
    with rig(robot, virtual_config(write_motor_data=True), configure=False) as r:
        r.emu.by_id[2].values[(ob.RATED_TORQUE, 0)] = 180
        sniffer = Sniffer(r.cfg)
        r.drv.configure()
        requests = [bytes(m.data) for m in sniffer.collect() if m.arbitration_id == ob.sdo_rx_cob(2)]
        sniffer.stop()
        assert bytes([0x23, 0x76, 0x60, 0x00]) + (250).to_bytes(4, "little") in requests
        assert r.emu.by_id[2].values[(ob.RATED_TORQUE, 0)] == 250


def test_a_swapped_drive_is_refused_by_its_identity(robot: RobotModel, tmp_path: Path) -> None:
    """Node 3's entry asks for product code 0x0402 and revision 0x00010000 (the emulated drives' 0x1018):
    bring-up passes. A drive with another product code on node 3 (a swapped or wrong drive) is refused in
    step 2, naming both codes, before NMT start (no drive OPERATIONAL, none powered)."""
    text = {"node_id: 3,": "node_id: 3, identity: {product_code: 0x0402, revision: 0x00010000},"}
    cfg = load_deploy(config_with(tmp_path, **text)).replace_bus(channel="identity")
    assert cfg.drives[2].identity == ((2, 0x0402), (3, 0x00010000))
    with rig(robot, cfg) as r:
        assert (r.run(3).status == 0).all()
    with rig(robot, replace(cfg, bus=replace(cfg.bus, channel="identity-swapped")), configure=False) as r:
        r.emu.by_id[3].object_dictionary[ob.IDENTITY][2].default = 0x0403  # what NMT reset communication loads
        with pytest.raises(CommunicationError, match=r"node 3 \(shoulder_rotation\): bring-up step 2 \(SDO "
                                                     r"configuration\): 0x1018:02 \(product code\) reads 0x00000403, "
                                                     r"the deploy config says 0x00000402"):
            r.drv.configure()
        assert all(d.nmt is not NmtState.OPERATIONAL and not d.power_on for d in r.emu.drives)


def test_joint_names_must_match_the_robot() -> None:
    with pytest.raises(ConfigError, match="differ"):
        CanMotorInterface(virtual_config(), ["a", "b", "c", "d", "e"])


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
