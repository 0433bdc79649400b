"""Test rig for the CAN driver: emulated drives and the driver on a private python-can ``virtual`` channel."""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import can
import numpy as np

from drivers.can_motor.config import DeployConfig
from drivers.can_motor.emulator import DriveEmulator, EmulatorClock, build_emulator
from drivers.can_motor.master import CanMotorInterface, Clock
from drivers.sim_backend.plant import Plant
from exort.deploy_config import load_deploy
from exort.model import RobotModel
from hal.types import JointCommand, JointState

Q0 = np.array([0.3, 0.3, 0.0, 1.0, 0.0])
_channels = itertools.count()


def make_plant(robot: RobotModel) -> Plant:
    return Plant(robot.model, viscous=robot.viscous_friction, coulomb=robot.coulomb_friction,
                 torque_limit=robot.torque_peak, hand_frame_id=robot.hand_frame_id)


def virtual_config(name: str = "exo5_virtual", *, strict_heartbeats: bool = False,
                   **drive_changes: object) -> DeployConfig:
    """The shipped virtual config on a fresh channel; ``drive_changes`` replace fields of every drive.

    Heartbeat supervision runs on wall time while these tests mostly run lockstep on a shared machine, where
    a stall of 60-100 ms happens; unless ``strict_heartbeats`` (the tests of heartbeat timing themselves),
    both directions get 2 s.
    """
    cfg = load_deploy(name).replace_bus(interface="virtual", channel=f"test-{next(_channels)}")
    if not strict_heartbeats:
        cfg = relax_heartbeats(cfg)
    if drive_changes:
        cfg = replace(cfg, drives=tuple(replace(d, **drive_changes) for d in cfg.drives))  # type: ignore[arg-type]
    return cfg


def relax_heartbeats(cfg: DeployConfig, ms: int = 2000) -> DeployConfig:
    """Heartbeat supervision of ``ms`` in both directions (the drives' 0x1016 and the master's)."""
    return replace(cfg, master=replace(cfg.master, drive_consumer_ms=ms),
                   drives=tuple(replace(d, heartbeat_timeout_ms=ms) for d in cfg.drives))


class Sniffer:
    """Every frame on the channel, in order (a third bus instance)."""

    def __init__(self, cfg: DeployConfig) -> None:
        self.bus = can.Bus(interface="virtual", channel=cfg.bus.channel)
        self.reader = can.BufferedReader()
        self.notifier = can.Notifier(self.bus, [self.reader], timeout=0.01)
        self.frames: list[can.Message] = []

    def collect(self, settle: float = 0.02) -> list[can.Message]:
        time.sleep(settle)
        while (m := self.reader.get_message(0.0)) is not None:
            self.frames.append(m)
        return self.frames

    def with_id(self, cob_id: int) -> list[bytes]:
        return [bytes(m.data) for m in self.collect() if m.arbitration_id == cob_id]

    def stop(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


@dataclass
class Rig:
    cfg: DeployConfig
    emu: DriveEmulator
    drv: CanMotorInterface
    robot: RobotModel

    def cycle(self, command: JointCommand | None = None) -> JointState:
        """One cycle: read, then write ``command`` (default: gravity compensation)."""
        state = self.drv.read()
        if command is None:
            command = JointCommand(self.robot.gravity(state.q))
        self.drv.write(command)
        return state

    def run(self, cycles: int, command: JointCommand | None = None, paced: bool = False) -> JointState:
        state = self.drv.state
        t_next = time.monotonic()
        for _ in range(cycles):
            state = self.cycle(command)
            if paced:
                t_next += self.cfg.period_s
                time.sleep(max(0.0, t_next - time.monotonic()))
        return state


@contextmanager
def rig(robot: RobotModel, cfg: DeployConfig | None = None, *, emulator_clock: EmulatorClock = "sync",
        driver_clock: Clock = "lockstep", deadline_s: float | None = 0.05, activate: bool = True,
        configure: bool = True, q0: np.ndarray = Q0) -> Iterator[Rig]:
    cfg = cfg or virtual_config()
    emu = build_emulator(cfg, make_plant(robot), clock=emulator_clock, q0=q0)
    emu.start()
    drv = CanMotorInterface(cfg, clock=driver_clock, deadline_s=deadline_s)
    try:
        if configure:
            drv.configure()
            if activate:
                drv.activate()
        yield Rig(cfg, emu, drv, robot)
    finally:
        drv.shutdown()
        emu.stop()
    assert emu.error is None, f"the emulator's thread failed: {emu.error!r}"
