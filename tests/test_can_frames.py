"""Frames on the bus, byte for byte against the CiA 301 / CiA 402 layouts (python-can ``virtual`` bus).

A sniffer (a third bus instance on the channel) records what the driver and the emulated drives send
during bring-up and the cyclic exchange.
"""

from __future__ import annotations

import struct

import can
import numpy as np
import pytest
from can_rig import Q0, Sniffer, rig, virtual_config

from drivers.can_motor.units import rad_to_counts
from exort.model import RobotModel
from hal.types import JointCommand


@pytest.fixture(scope="module")
def capture(robot: RobotModel) -> tuple[list[can.Message], dict[str, object]]:
    """Bring-up, 5 cycles with 10 N·m on joint 0 (others 0), an over-current on node 2, a brake command."""
    cfg = virtual_config()
    sniffer = Sniffer(cfg)
    info: dict[str, object] = {"cfg": cfg}
    with rig(robot, cfg) as r:
        tau = np.zeros(5)
        tau[0] = 10.0
        for _ in range(5):
            r.cycle(JointCommand(tau))
        info["state"] = r.drv.read()
        r.drv.write(JointCommand(tau))
        r.emu.inject(2, "overcurrent")
        r.run(3, JointCommand(tau))
        info["status"] = r.drv.read().status.copy()
        r.drv.write(JointCommand.torque_off(5))
        r.run(2, JointCommand.torque_off(5))
    frames = sniffer.collect()
    sniffer.stop()
    return frames, info


def data(frames: list[can.Message], cob: int) -> list[bytes]:
    return [bytes(m.data) for m in frames if m.arbitration_id == cob and not m.is_error_frame]


def test_nmt_commands(capture: tuple[list[can.Message], dict[str, object]]) -> None:
    frames, _ = capture
    nmt = data(frames, 0x000)
    # CiA 301 §7.2.8.3.1: 2 bytes, command specifier then node id; reset communication 0x82, start 0x01,
    # enter pre-operational 0x80 (at shutdown)
    for node in range(1, 6):
        assert bytes([0x82, node]) in nmt
        assert bytes([0x01, node]) in nmt
        assert bytes([0x80, node]) in nmt
    assert nmt.index(bytes([0x82, 1])) < nmt.index(bytes([0x01, 1])) < nmt.index(bytes([0x80, 1]))


def test_boot_up_and_heartbeats(capture: tuple[list[can.Message], dict[str, object]]) -> None:
    frames, _ = capture
    hb = data(frames, 0x703)
    assert hb[0] == b"\x00"  # boot-up message after reset communication (CiA 301 §7.2.8.3.2.1)
    assert b"\x7f" in hb and b"\x05" in hb  # pre-operational, then operational heartbeats
    master = data(frames, 0x77F)  # the master's own heartbeat (node 127): OPERATIONAL
    assert master and all(d == b"\x05" for d in master)


def test_sdo_expedited_frames(capture: tuple[list[can.Message], dict[str, object]]) -> None:
    frames, _ = capture
    req, resp = data(frames, 0x601), data(frames, 0x581)
    # upload 0x1000: ccs=2 → 0x40; response scs=2, expedited, size indicated, 4 bytes → 0x43, 0x00020192 LE
    assert bytes([0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]) in req
    assert bytes([0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]) in resp
    # download 0x1017 = 20 ms (UNSIGNED16): ccs=1, e=1, s=1, n=2 → 0x2B
    assert bytes([0x2B, 0x17, 0x10, 0x00, 0x14, 0x00, 0, 0]) in req
    assert bytes([0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]) in resp  # download response
    # consumer heartbeat 0x1016:01 = node 127, 100 ms (the shipped config; UNSIGNED32, n=0 → 0x23)
    assert bytes([0x23, 0x16, 0x10, 0x01, 0x64, 0x00, 0x7F, 0x00]) in req
    # modes of operation 0x6060 = 10 (CST), INTEGER8 → 0x2F
    assert bytes([0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0]) in req
    # TPDO1 disabled (bit 31), mapped (statusword, position, torque), transmission type 1, re-enabled
    assert bytes([0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x80]) in req
    assert bytes([0x2F, 0x00, 0x1A, 0x00, 0x00, 0, 0, 0]) in req
    assert bytes([0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60]) in req
    assert bytes([0x23, 0x00, 0x1A, 0x02, 0x20, 0x00, 0x64, 0x60]) in req
    assert bytes([0x23, 0x00, 0x1A, 0x03, 0x10, 0x00, 0x77, 0x60]) in req
    assert bytes([0x2F, 0x00, 0x1A, 0x00, 0x03, 0, 0, 0]) in req
    assert bytes([0x2F, 0x00, 0x18, 0x02, 0x01, 0, 0, 0]) in req
    assert bytes([0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x00]) in req
    assert req.index(bytes([0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x80])) < req.index(
        bytes([0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60]))


def test_sync_rpdo_and_tpdo_frames(capture: tuple[list[can.Message], dict[str, object]], robot: RobotModel) -> None:
    frames, info = capture
    syncs = [m for m in frames if m.arbitration_id == 0x080]
    assert syncs and all(m.dlc == 0 for m in syncs)  # SYNC without counter: DLC 0
    rpdo = data(frames, 0x201)
    # enable sequence on the RPDO: shutdown 0x06, switch on 0x07, enable operation 0x0F, target 0
    words = [struct.unpack("<H", d[:2])[0] for d in rpdo]
    assert words[:3] == [0x06, 0x07, 0x0F]
    # 10 N·m at the joint = 10 / (100 × 0.25 N·m / 1000) = 400 ‰ = 0x0190
    assert bytes([0x0F, 0x00, 0x90, 0x01]) in rpdo
    assert rpdo[-1] == bytes([0x02, 0x00, 0x00, 0x00])  # brake command: quick stop, zero torque
    tpdo = data(frames, 0x184)  # elbow: statusword, position, torque
    assert all(len(d) == 8 for d in tpdo)
    sw, pos, tq = struct.unpack("<Hih", tpdo[0])
    assert sw & 0x4F == 0x40 and tq == 0  # SWITCH ON DISABLED at the first SYNC, no torque
    cfg = info["cfg"]
    scaling = cfg.drives[3].scaling  # type: ignore[attr-defined]
    assert abs(pos - rad_to_counts(Q0[3], scaling.rad_per_count, scaling.zero_offset)) <= 1
    enabled = [struct.unpack("<Hih", d)[0] for d in tpdo]
    assert 0x1237 in enabled  # OPERATION ENABLED + voltage, remote, drive follows command (bit 12)


def test_emcy_frame_and_drive_fault(capture: tuple[list[can.Message], dict[str, object]]) -> None:
    frames, info = capture
    emcy = data(frames, 0x082)
    # CiA 301 §7.2.7.3.1: error code 0x2310 (LE), error register 0x03 (generic + current), 5 bytes vendor
    assert emcy == [bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0])]
    status = info["status"]
    assert status[1] & 4  # DRIVE_FAULT on joint 2 (node 2)
    assert not (status[[0, 2, 3, 4]] & 4).any()
    tpdo = data(frames, 0x182)
    assert any(struct.unpack("<H", d[:2])[0] & 0x4F == 0x08 for d in tpdo)  # statusword FAULT
