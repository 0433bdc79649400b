"""The emulator without its thread, paired with the driver through ``DriveEmulator.master_bus()``: the drives
answer inside the master's ``send``, the arm integrates a period once that period's RPDOs are in, and the
emulator's SYNC clock. Every check here is on frames and counters, none on wall-clock timing."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import can
import numpy as np
from can_rig import Q0, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.emulator import DriveEmulator, build_emulator
from drivers.can_motor.master import CanMotorInterface
from drivers.sim_backend.build import make_plant
from exort.model import RobotModel
from hal.types import JointCommand

SYNC = can.Message(arbitration_id=ob.SYNC_COB, data=b"", is_extended_id=False)


@contextmanager
def pumped(robot: RobotModel) -> Iterator[tuple[DriveEmulator, CanMotorInterface, can.BusABC]]:
    cfg = virtual_config()
    emu = build_emulator(cfg, make_plant(robot), clock="sync", q0=Q0).start(thread=False)
    bus = emu.master_bus()
    drv = CanMotorInterface(cfg, clock="lockstep", bus=bus, deadline_s=0.05)
    try:
        drv.configure()
        drv.activate()
        yield emu, drv, bus
    finally:
        drv.shutdown()
        bus.shutdown()
        emu.stop()


def test_the_drives_answer_a_sync_before_send_returns(robot: RobotModel) -> None:
    with pumped(robot) as (emu, drv, bus):
        drv.write(JointCommand(robot.gravity(drv.read().q)))
        bus.send(SYNC)
        frames = []
        while (m := bus.recv(0.0)) is not None:  # nothing waited for: the TPDOs are queued already
            frames.append(m)
        tpdos = [m for m in frames if 0x181 <= m.arbitration_id <= 0x185]
        assert sorted(m.arbitration_id for m in tpdos) == [0x181, 0x182, 0x183, 0x184, 0x185]
        assert all(len(m.data) == 8 for m in tpdos)
        assert emu.error is None


def test_the_arm_advances_a_period_once_every_rpdo_is_in(robot: RobotModel) -> None:
    with pumped(robot) as (emu, drv, bus):
        state = drv.read()
        steps = round(drv.period_s * emu.plant.rate_hz)  # plant sub-steps in one SYNC period
        ticks = emu.plant.ticks
        drv.write(JointCommand(robot.gravity(state.q)))  # all five RPDOs: the period's torques are known
        assert emu.plant.ticks == ticks + steps
        drv.read()  # the SYNC then only samples: no second advance for the same period
        assert emu.plant.ticks == ticks + steps
        # a period in which drive 5's RPDO does not come advances at the SYNC instead, once
        rpdo = drv.cyclic.rpdos[0]
        rpdo.codec.pack_into(rpdo.message.data, 0, 0x0F, 0)
        for r in drv.cyclic.rpdos[:4]:
            bus.send(r.message)
        assert emu.plant.ticks == ticks + steps
        drv.read()
        assert emu.plant.ticks == ticks + 2 * steps


def test_fault_time_counts_sync_periods_on_the_sync_clock(robot: RobotModel) -> None:
    with pumped(robot) as (emu, drv, _):
        first = emu.counters.syncs  # bring-up and the enable sequence have sent SYNCs already
        before = emu.seconds_since_first_sync
        for _ in range(7):
            drv.write(JointCommand(robot.gravity(drv.read().q)))
        assert emu.counters.syncs == first + 7
        np.testing.assert_allclose(emu.seconds_since_first_sync - before, 7 * drv.period_s)
