"""The emulator against hand-built CiA 301 / CiA 402 frames, answers checked byte for byte.

Each test brings the rig up (lockstep, simulated time), then sends frames from a third bus on the channel and
pumps the emulator, which answers within the pump.
"""

from __future__ import annotations

import itertools
import struct

import can
import canopen
import pytest
from can_rig import Rig, Sniffer, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DEFAULT_EDS
from drivers.can_motor.emulator import EmulatedDrive
from exort.model import RobotModel


def exchange(r: Rig, sniffer: Sniffer, cob: int, payload: bytes = b"", *, remote: bool = False) -> list[can.Message]:
    """Send one frame from the sniffer's bus, pump the emulator, and return what came on the bus since."""
    start = len(sniffer.collect())
    sniffer.bus.send(can.Message(arbitration_id=cob, data=payload, is_extended_id=False, is_remote_frame=remote,
                                 dlc=8 if remote else len(payload)))
    r.emu.pump()
    return sniffer.collect()[start:]


def sdo(r: Rig, sniffer: Sniffer, node: int, request: bytes) -> bytes:
    """The SDO server's one response to ``request`` (8 bytes)."""
    answers = [bytes(m.data) for m in exchange(r, sniffer, 0x600 + node, request) if m.arbitration_id == 0x580 + node]
    assert len(answers) == 1, answers
    return answers[0]


def upload(index: int, sub: int) -> bytes:
    return struct.pack("<BHB4x", 0x40, index, sub)


def test_sdo_uploads_of_actual_values_are_live(robot: RobotModel) -> None:
    """0x6064 and 0x6077 read by SDO are the drive's values now (CiA 301 expedited upload responses: 0x43 for
    4 bytes, 0x4B for 2), not what a TPDO last sampled."""
    with rig(robot) as r:
        r.run(5)
        sniffer = Sniffer(r.cfg)
        drive = r.emu.by_id[2]
        torque = sdo(r, sniffer, 2, upload(ob.TORQUE_ACTUAL, 0))
        expected = round(drive.tau / drive.scaling.nm_per_permille)
        assert expected != 0
        assert torque == struct.pack("<BHBh2x", 0x4B, ob.TORQUE_ACTUAL, 0, expected)
        r.emu.plant.q[1] += 0.1  # the joint moved since the last SYNC
        r.emu.measure()
        position = sdo(r, sniffer, 2, upload(ob.POSITION_ACTUAL, 0))
        assert position == struct.pack("<BHBi", 0x43, ob.POSITION_ACTUAL, 0, drive.position_counts_now)
        sniffer.stop()


def test_sdo_target_writes_take_effect_and_a_download_without_size_is_taken(robot: RobotModel) -> None:
    """0x6071 written by SDO (0x2B: 2 bytes) is the torque target at once; an expedited download without a size
    indication (0x22, CiA 301 7.2.4.3.3) to the 16-bit 0x6072 is taken as 2 bytes and confirmed (0x60)."""
    with rig(robot) as r:
        r.run(3)
        sniffer = Sniffer(r.cfg)
        drive = r.emu.by_id[1]
        answer = sdo(r, sniffer, 1, struct.pack("<BHBh2x", 0x2B, ob.TARGET_TORQUE, 0, 123))
        assert answer == struct.pack("<BHB4x", 0x60, ob.TARGET_TORQUE, 0)
        assert drive.target_applied[ob.TARGET_TORQUE] == 123
        answer = sdo(r, sniffer, 1, struct.pack("<BHBI", 0x22, ob.MAX_TORQUE, 0, 1000))
        assert answer == struct.pack("<BHB4x", 0x60, ob.MAX_TORQUE, 0)
        assert drive.values[(ob.MAX_TORQUE, 0)] == 1000
        sniffer.stop()


def test_a_sub_index_that_does_not_exist_aborts_0x06090011(robot: RobotModel) -> None:
    with rig(robot, activate=False) as r:
        sniffer = Sniffer(r.cfg)
        answer = sdo(r, sniffer, 3, upload(ob.STATUSWORD, 5))
        assert answer == struct.pack("<BHBI", 0x80, ob.STATUSWORD, 5, 0x06090011)
        answer = sdo(r, sniffer, 3, upload(ob.TPDO_COMM, 9))
        assert answer == struct.pack("<BHBI", 0x80, ob.TPDO_COMM, 9, 0x06090011)
        sniffer.stop()


def test_the_eds_lists_0x1014_and_the_drive_answers_it(robot: RobotModel) -> None:
    od = canopen.import_od(str(DEFAULT_EDS), 4)
    assert od[0x1014].default == 0x84
    with rig(robot, activate=False) as r:
        sniffer = Sniffer(r.cfg)
        assert sdo(r, sniffer, 4, upload(0x1014, 0)) == struct.pack("<BHBI", 0x43, 0x1014, 0, 0x84)
        sniffer.stop()


def test_a_remote_request_for_a_tpdo_is_answered(robot: RobotModel) -> None:
    """The TPDO COB-IDs exort writes leave bit 30 clear (RTR allowed): an RTR for 0x181 gets node 1's TPDO1."""
    with rig(robot) as r:
        r.run(2)
        sniffer = Sniffer(r.cfg)
        answers = [m for m in exchange(r, sniffer, 0x181, remote=True) if m.arbitration_id == 0x181]
        assert len(answers) == 1 and not answers[0].is_remote_frame and len(answers[0].data) == 8
        status, position, _ = struct.unpack("<Hih", answers[0].data)
        assert status & 0x6F == 0x27 and position == r.emu.by_id[1].position_counts_now  # OPERATION ENABLED
        sniffer.stop()


def configure_tpdo2(r: Rig, sniffer: Sniffer, transmission_type: int, event_timer_ms: int = 0,
                    inhibit_100us: int = 0) -> None:
    """Node 1's TPDO2 (0x281): the statusword alone, of ``transmission_type``, by SDO as CiA 301 7.4.8 says
    (the inhibit time written while the PDO is invalid, as 7.5.2.35 requires)."""
    def write(index: int, sub: int, fmt: str, value: int) -> None:
        size = struct.calcsize("<" + fmt)
        payload = struct.pack("<" + fmt, value).ljust(4, b"\0")
        request = struct.pack("<BHB", 0x23 | (4 - size) << 2, index, sub) + payload
        assert sdo(r, sniffer, 1, request)[0] == 0x60, (hex(index), sub)

    write(0x1801, 1, "I", 0x281 | ob.PDO_INVALID)
    write(0x1A01, 0, "B", 0)
    write(0x1A01, 1, "I", 0x60410010)
    write(0x1A01, 0, "B", 1)
    write(0x1801, 2, "B", transmission_type)
    write(0x1801, 3, "H", inhibit_100us)
    write(0x1801, 5, "H", event_timer_ms)
    write(0x1801, 1, "I", 0x281)


def tpdo2(sniffer: Sniffer, start: int) -> list[can.Message]:
    return [m for m in sniffer.collect()[start:] if m.arbitration_id == 0x281 and not m.is_remote_frame]


@pytest.mark.parametrize(("tt", "timer_ms", "sent"), [
    (0, 0, 1),  # synchronous acyclic: once, the statusword then unchanged
    (252, 0, 0),  # synchronous, RTR only
    (253, 0, 0),  # asynchronous, RTR only
    (254, 7, 7),  # event-driven with a 7 ms event timer: at 7, 14, ... 49 ms of the 50
    (255, 0, 1),  # event-driven, no timer: only on a change (the first)
])
def test_tpdo_transmission_types_and_the_event_timer(robot: RobotModel, tt: int, timer_ms: int, sent: int) -> None:
    with rig(robot) as r:
        r.run(3)
        sniffer = Sniffer(r.cfg)
        configure_tpdo2(r, sniffer, tt, timer_ms)
        start = len(sniffer.collect())
        r.run(25)  # 50 ms of the 2 ms period
        frames = tpdo2(sniffer, start)
        assert len(frames) == sent, [r.time.now() for _ in frames]
        assert all(struct.unpack("<H", m.data)[0] & 0x6F == 0x27 for m in frames)
        if tt in (252, 253):
            answers = [m for m in exchange(r, sniffer, 0x281, remote=True) if m.arbitration_id == 0x281]
            assert len(answers) == 1 and len(answers[0].data) == 2
        sniffer.stop()


def tpdo2_times(r: Rig) -> list[tuple[float, bytes]]:
    """From now on, (emulator time [s], payload) of every TPDO2 node 1 sends."""
    sent: list[tuple[float, bytes]] = []
    send_all = r.emu.tx.send_all

    def recording(drive: EmulatedDrive, frames: list[tuple[int, bytes]]) -> None:
        sent.extend((r.time.now(), data) for cob, data in frames if cob == 0x281)
        send_all(drive, frames)

    r.emu.tx.send_all = recording  # type: ignore[method-assign]
    return sent


@pytest.mark.parametrize(("inhibit_100us", "gap_s"), [(0, 0.001), (50, 0.005), (75, 0.0075)])
def test_the_inhibit_time_spaces_an_event_driven_tpdo(robot: RobotModel, inhibit_100us: int, gap_s: float) -> None:
    """Type 254 with a 1 ms event timer: without an inhibit time it goes out every 1 ms; with 0x1801:03 = 50
    (× 100 µs = 5 ms) or 75 (7.5 ms) never sooner than that after the last one, and at that gap exactly (the
    timer has long run out). Each frame is the 2-byte statusword (OPERATION ENABLED)."""
    with rig(robot) as r:
        r.run(3)
        sniffer = Sniffer(r.cfg)
        configure_tpdo2(r, sniffer, 254, 1, inhibit_100us)
        sent = tpdo2_times(r)
        r.run(25)  # 50 ms of the 2 ms period
        gaps = [b[0] - a[0] for a, b in itertools.pairwise(sent)]
        assert len(sent) >= round(0.045 / gap_s) and gaps == pytest.approx([gap_s] * len(gaps), abs=1e-9), gaps
        assert all(len(data) == 2 and struct.unpack("<H", data)[0] & 0x6F == 0x27 for _, data in sent)
        sniffer.stop()


def test_a_change_within_the_inhibit_time_goes_out_when_it_ends(robot: RobotModel) -> None:
    """Type 255, no timer, inhibit time 10 ms (0x1801:03 = 100): node 1's statusword changes within 2 ms of a
    TPDO2 going out; the next TPDO2 leaves 10 ms after that one, not before, and carries the new statusword."""
    with rig(robot) as r:
        r.run(3)
        sniffer = Sniffer(r.cfg)
        sent = tpdo2_times(r)
        configure_tpdo2(r, sniffer, 255, 0, 100)
        while not sent:
            r.cycle()
        first_at, first = sent[0]
        drive = r.emu.by_id[1]
        statusword = drive.statusword
        drive.statusword = lambda: statusword() | 1 << 14  # type: ignore[method-assign]  # manufacturer bit 14
        changed_at = r.time.now()
        r.run(10)
        assert changed_at - first_at < 0.002
        assert [at - first_at for at, _ in sent[1:]] == [pytest.approx(0.010, abs=1e-9)]
        assert sent[1][1] == struct.pack("<H", struct.unpack("<H", first)[0] | 1 << 14)
        sniffer.stop()


@pytest.mark.parametrize(("option", "state", "emcy"), [
    (0, State.OPERATION_ENABLED, None),
    (1, State.FAULT, 0x8100),
    (2, State.SWITCH_ON_DISABLED, None),
    (3, State.QUICK_STOP_ACTIVE, None),
])
def test_leaving_operational_follows_0x6007(robot: RobotModel, option: int, state: State, emcy: int | None) -> None:
    """NMT enter pre-operational to an enabled drive: its 0x6007 abort connection option decides (CiA 402)."""
    with rig(robot, virtual_config(abort_connection_option=option)) as r:
        r.run(3)
        sniffer = Sniffer(r.cfg)
        frames = exchange(r, sniffer, 0x000, bytes([0x80, 5]))
        drive = r.emu.by_id[5]
        assert drive.state is state, drive.events[-3:]
        emcys = [bytes(m.data) for m in frames if m.arbitration_id == 0x85]
        assert emcys == ([] if emcy is None else [struct.pack("<HB5x", emcy, 0x11)])
        exchange(r, sniffer, 0x000, bytes([0x01, 5]))  # started again: its statusword for the master's shutdown
        sniffer.stop()
