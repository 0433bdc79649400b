"""Interoperability: the ``canopen`` library (a CANopen stack this project did not write) as the peer.

Its SDO client reads and writes the emulator's object dictionary (expedited and segmented), its NMT
master starts, stops and resets the emulated drive, and its PDO support reads back the mapping.
"""

from __future__ import annotations

from collections.abc import Iterator

import canopen
import pytest
from can_rig import virtual_config

from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DEFAULT_EDS
from drivers.can_motor.emulator import DriveEmulator, build_emulator
from drivers.sim_backend.build import make_plant
from exort.model import RobotModel

#: how long canopen waits for an answer that comes: the emulator is a thread of this process, which a loaded
#: machine can stall for a while; only a hung emulator takes this long
ANSWER_S = 10.0


def heartbeat_state(node: canopen.RemoteNode, state: str) -> str:
    """Until a heartbeat says ``state`` (those sent before the NMT command took effect come first), at most 100
    heartbeats; the last state seen."""
    seen = ""
    for _ in range(100):
        seen = node.nmt.wait_for_heartbeat(ANSWER_S)
        if seen == state:
            break
    return seen


@pytest.fixture
def peer(robot: RobotModel) -> Iterator[tuple[canopen.RemoteNode, DriveEmulator]]:
    cfg = virtual_config()
    emu = build_emulator(cfg, make_plant(robot), clock="sync")
    network = canopen.Network()
    network.connect(interface="virtual", channel=cfg.bus.channel)
    node = network.add_node(2, str(DEFAULT_EDS))
    node.sdo.RESPONSE_TIMEOUT = ANSWER_S
    emu.start()
    try:
        yield node, emu
    finally:
        network.disconnect()
        emu.stop()
    assert emu.error is None


def test_sdo_client_reads_and_writes_the_object_dictionary(peer: tuple[canopen.RemoteNode, DriveEmulator]) -> None:
    node, emu = peer
    assert node.sdo[0x1000].raw == 0x00020192  # CiA 402 servo drive
    assert node.sdo["Identity object"]["Product code"].raw == 0x402
    assert node.sdo[0x1008].raw == "exort CiA-402 servo drive emulator"  # segmented upload (> 4 bytes)
    node.sdo[0x6072].raw = 1500
    assert node.sdo[0x6072].raw == 1500
    assert emu.by_id[2].values[(0x6072, 0)] == 1500
    node.sdo.download(0x6085, 0, (123456).to_bytes(4, "little"), force_segment=True)  # segmented download
    assert node.sdo[0x6085].raw == 123456
    node.sdo[0x6060].raw = 9
    assert node.sdo[0x6061].raw == 9  # modes of operation display follows
    assert node.sdo[0x6041].raw & 0x4F == 0x40  # SWITCH ON DISABLED
    node.sdo[0x6040].raw = 0x06  # controlword over SDO: shutdown
    assert node.sdo[0x6041].raw & 0x6F == 0x21  # READY TO SWITCH ON
    assert emu.by_id[2].state is State.READY_TO_SWITCH_ON


def test_sdo_aborts_have_the_cia301_codes(peer: tuple[canopen.RemoteNode, DriveEmulator]) -> None:
    node, _ = peer
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x2345, 0, b"\x00")
    assert info.value.code == 0x06020000  # object does not exist
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x6041, 0, b"\x00\x00")
    assert info.value.code == 0x06010002  # read only
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x6072, 0, b"\x00")
    assert info.value.code == 0x06070010  # length does not match the type
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x6060, 0, b"\x03")
    assert info.value.code == 0x06090030  # mode 3 (profile velocity) is not supported
    # PDO mapping rules (CiA 301 §7.5.2.36): only while the PDO is invalid and sub 0 is 0
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x1A00, 1, (0x60410010).to_bytes(4, "little"))
    assert info.value.code == 0x08000022
    node.sdo[0x1800][1].raw = 0x80000182
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x1A00, 1, (0x60410010).to_bytes(4, "little"))
    assert info.value.code == 0x08000022  # sub 0 still 3
    node.sdo[0x1A00][0].raw = 0
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x1A00, 1, (0x10170010).to_bytes(4, "little"))  # 0x1017 is not mappable
    assert info.value.code == 0x06040041
    with pytest.raises(canopen.SdoAbortedError) as info:
        node.sdo.download(0x1A00, 1, (0x60640010).to_bytes(4, "little"))  # position with a wrong length
    assert info.value.code == 0x06040041


def test_nmt_master_and_pdo_read_back(peer: tuple[canopen.RemoteNode, DriveEmulator]) -> None:
    node, emu = peer
    node.sdo[0x1017].raw = 10  # heartbeat every 10 ms, so canopen's NMT master sees the state
    node.nmt.state = "OPERATIONAL"
    assert heartbeat_state(node, "OPERATIONAL") == "OPERATIONAL"
    node.nmt.state = "STOPPED"
    assert heartbeat_state(node, "STOPPED") == "STOPPED"
    with pytest.raises(canopen.SdoCommunicationError):  # no SDO in STOPPED: waits for an answer that never comes
        node.sdo.RESPONSE_TIMEOUT = 0.1
        node.sdo[0x1000].raw  # noqa: B018
    node.sdo.RESPONSE_TIMEOUT = ANSWER_S
    node.nmt.state = "RESET COMMUNICATION"
    node.nmt.wait_for_bootup(ANSWER_S)
    assert emu.by_id[2].values[(0x1017, 0)] == 0  # communication parameters back to the EDS defaults
    node.tpdo.read()  # canopen reads the mapping over SDO
    node.rpdo.read()
    names = [v.name for v in node.tpdo[1].map]
    assert names == ["Statusword", "Position actual value", "Torque actual value"]
    assert node.tpdo[1].cob_id == 0x182
    assert [v.name for v in node.rpdo[1].map] == ["Controlword", "Target torque"]
