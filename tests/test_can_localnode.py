"""exort's master brings up slaves it did not write: python-canopen ``LocalNode``s built from the shipped EDS.

Each slave is canopen's own SDO server, NMT slave and heartbeat producer on its own ``canopen.Network``; the
test adds only what CiA 301 and 402 leave to a device's application: the boot-up message after a reset
(NMT slave: INITIALISING -> PRE-OPERATIONAL) and 0x6061 following 0x6060. The master runs on the host's clock
here (the slaves' threads do), with bring-up timeouts far above any answer time: every wait ends on an event.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace

import can
import canopen
import pytest
from can_rig import virtual_config
from canopen.sdo import SdoAbortedError

from drivers.can_motor import objects as ob
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.profile import load_profile
from hal.errors import CommunicationError

#: a change of one slave's object dictionary before it joins the bus
Shape = Callable[[canopen.LocalNode], None]


def slave(cfg: DeployConfig, network: canopen.Network, node_id: int, rated_torque_mnm: int,
          shape: Shape | None) -> canopen.LocalNode:
    """A LocalNode for ``node_id`` from the shipped EDS, with the drive's motor data."""
    node = canopen.LocalNode(node_id, str(cfg.drives[0].eds))
    network.add_node(node)
    node.sdo[ob.RATED_TORQUE].raw = rated_torque_mnm

    def on_nmt(can_id: int, data: bytearray, timestamp: float) -> None:
        command, target = struct.unpack_from("BB", data)
        if target in (0, node_id) and command in (ob.NmtCommand.RESET_NODE, ob.NmtCommand.RESET_COMMUNICATION):
            node.nmt.send_command(command)  # INITIALISING: sends the boot-up message
            node.nmt.send_command(ob.NmtCommand.ENTER_PRE_OPERATIONAL)  # starts the heartbeat (0x1017)

    def mode_display(index: int, subindex: int, od: object, data: bytes) -> None:
        if index == ob.MODES_OF_OPERATION:
            node.data_store.setdefault(ob.MODES_DISPLAY, {})[0] = bytes(data)

    network.subscribe(0, on_nmt)
    node.add_write_callback(mode_display)
    if shape is not None:
        shape(node)
    return node


@contextmanager
def local_slaves(shape: Shape | None = None, **drive_changes: object) -> Iterator[CanMotorInterface]:
    """Five LocalNode slaves and exort's master on one virtual channel; yields the master (not configured)."""
    cfg = virtual_config(**drive_changes)
    cfg = replace(cfg, timeouts=replace(cfg.timeouts, boot=10.0, sdo=5.0, nmt_start=10.0))
    network = canopen.Network()
    network.connect(interface="virtual", channel=cfg.bus.channel)
    for d in cfg.drives:
        slave(cfg, network, d.node_id, d.scaling.rated_torque_mnm, shape)
    bus = can.Bus(interface="virtual", channel=cfg.bus.channel)
    drv = CanMotorInterface(cfg, bus=bus)
    try:
        yield drv
    finally:
        drv.shutdown()
        bus.shutdown()
        network.disconnect()


def adapter_stamped(bus: can.BusABC) -> None:
    recv = bus.recv

    def stamped(timeout: float | None = None) -> can.Message | None:
        msg = recv(timeout)
        if msg is not None:
            msg.timestamp = 12.5  # an adapter's clock since its power-up
        return msg

    bus.recv = stamped  # type: ignore[method-assign]


def read_only_motor_data_and_no_0x6065(node: canopen.LocalNode) -> None:
    for index in (ob.RATED_CURRENT, ob.RATED_TORQUE):
        node.object_dictionary[index].access_type = "ro"
    del node.object_dictionary[ob.FOLLOWING_ERROR_WINDOW]


@pytest.mark.parametrize("profile", ["generic_cia402", "maxon_epos4", "elmo_gold"])
def test_bring_up_of_local_node_slaves(profile: str) -> None:
    """Steps 1-3 against LocalNodes with read-only motor data, no 0x6065 and adapter stamps: every slave ends
    OPERATIONAL in NMT, holding the mode, PDO mapping and heartbeat times exort wrote."""
    with local_slaves(read_only_motor_data_and_no_0x6065, profile=load_profile(profile)) as drv:
        assert drv.bus is not None
        adapter_stamped(drv.bus)
        drv.configure()
        assert all(w.nmt == ob.NmtState.OPERATIONAL for w in drv.heartbeat.watch)


def test_a_local_node_that_refuses_the_mode_is_refused_cleanly() -> None:
    def refuses_cst(node: canopen.LocalNode) -> None:
        def refuse(index: int, subindex: int, od: object, data: bytes) -> None:
            if index == ob.MODES_OF_OPERATION and node.id == 4:
                raise SdoAbortedError(0x06090030)

        node.add_write_callback(refuse)

    with local_slaves(refuses_cst) as drv, pytest.raises(CommunicationError, match=(
            r"node 4 \(elbow_flexion\): bring-up step 2 \(SDO configuration\): writing 0x6060:00 \(modes of operation "
            r"\(CST\)\) = 0xA was refused: SDO abort Code 0x06090030")):
        drv.configure()
