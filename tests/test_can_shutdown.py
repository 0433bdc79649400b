"""A normal shutdown of CanMotorInterface against emulated drives: the drives' heartbeat consumers, the NMT
frames, and the bus capture in every format."""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from can_rig import Sniffer, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.bringup import master_cob_ids
from drivers.can_motor.capture import FORMATS
from drivers.can_motor.objects import NmtCommand
from exort.model import RobotModel
from hal.errors import CommunicationError


@pytest.mark.parametrize("suffix", FORMATS)
def test_a_normal_shutdown_trips_no_heartbeat_consumer_and_the_capture_holds_it(
        robot: RobotModel, tmp_path: Path, suffix: str) -> None:
    """After a normal shutdown no drive sends EMCY (its heartbeat consumer was switched off, 0x1016:01 time 0,
    while the master's heartbeat still went), however long the bus stays quiet; the capture, in every format
    and read back with python-can's reader, ends after the shutdown's NMT frames and marks the master's frames
    (NMT, SYNC, RPDOs, SDO requests, its heartbeat) as transmitted and the drives' as received."""
    cfg = virtual_config()
    log = tmp_path / f"bus{suffix}"
    with rig(robot, cfg, can_log=log) as r:
        r.run(10)
        sniffer = Sniffer(cfg)
        r.drv.shutdown()
        r.time.sleep(10 * cfg.master.drive_consumer_ms / 1000.0)
        after = sniffer.collect()
        sniffer.stop()
        assert not [m for m in after if 0x081 <= m.arbitration_id <= 0x0FF], "EMCY after a normal shutdown"
        assert all("lost the master" not in " ".join(d.events) for d in r.emu.drives)
    frames = list(can.LogReader(str(log)))
    nmt_pre_operational = [bytes([NmtCommand.ENTER_PRE_OPERATIONAL, d.node_id]) for d in cfg.drives]
    nmt = [bytes(m.data) for m in frames if m.arbitration_id == ob.NMT_COB]
    assert nmt[-len(cfg.drives):] == nmt_pre_operational
    first_pre_operational = next(k for k, m in enumerate(frames) if m.arbitration_id == ob.NMT_COB
                                 and bytes(m.data) == nmt_pre_operational[0])
    for d in cfg.drives:  # the last 0x1016:01 download (CiA 301: 0x23, 4 bytes) to each drive: master node, 0 ms
        writes = [k for k, m in enumerate(frames) if m.arbitration_id == ob.sdo_rx_cob(d.node_id)
                  and bytes(m.data[:4]) == bytes([0x23, 0x16, 0x10, 0x01])]
        assert bytes(frames[writes[-1]].data) == bytes([0x23, 0x16, 0x10, 0x01, 0, 0, cfg.master.node_id, 0])
        assert writes[-1] < first_pre_operational
    sent = master_cob_ids(cfg)
    assert {m.arbitration_id for m in frames if not m.is_rx} == sent
    assert all(m.is_rx for m in frames if m.arbitration_id not in sent)


def test_shutdown_finishes_every_step_when_one_fails(robot: RobotModel, tmp_path: Path) -> None:
    """Node 2 refuses to switch its heartbeat consumer off (0x1016 read-only): shutdown raises that refusal,
    naming the node and the object, after every other step: the other drives disarmed, every drive sent NMT
    pre-operational, the capture closed and readable, the bus released."""
    cfg = virtual_config()
    log = tmp_path / "bus.blf"
    with rig(robot, cfg, can_log=log) as r:
        r.run(5)
        r.emu.drives[1].object_dictionary[ob.CONSUMER_HEARTBEAT][1].access_type = "ro"
        with pytest.raises(CommunicationError, match=r"node 2 \(shoulder_abduction\).*0x1016:01"):
            r.drv.shutdown()
        assert r.drv.bus is None and r.drv.capture is not None and r.drv.capture.notifier is None
    frames = list(can.LogReader(str(log)))
    nmt = [bytes(m.data) for m in frames if m.arbitration_id == ob.NMT_COB]
    assert nmt[-len(cfg.drives):] == [bytes([NmtCommand.ENTER_PRE_OPERATIONAL, d.node_id]) for d in cfg.drives]
    disarmed = {m.arbitration_id - 0x600 for m in frames if 0x601 <= m.arbitration_id <= 0x67F
                and bytes(m.data) == bytes([0x23, 0x16, 0x10, 0x01, 0, 0, cfg.master.node_id, 0])}
    assert disarmed == {d.node_id for d in cfg.drives}  # node 2 was asked too, and refused
