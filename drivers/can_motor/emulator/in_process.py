"""The CAN master on drives emulated in its own process (``exort run --backend can_motor --emulate``).

python-can's ``virtual`` interface joins only the buses of one process, so ``exort emulate`` in a second
process cannot serve ``exort run`` (``drivers.can_motor.config.VIRTUAL_ONE_PROCESS``). Here the emulator of
the deploy config's drives runs inside the run, without a thread of its own: the master's bus is the
emulator's ``master_bus()`` (``pumping_bus.PumpingBus``), so the drives answer every SYNC, SDO and NMT
frame before the master's ``send`` returns, as drives on their own hardware do, and never wait for the
loop's GIL. The simulated arm starts at the loop's initial pose and advances one control period a SYNC
(``clock="sync"``), so it never falls behind the wall clock. The emulator's work is part of the loop's
cycle (``compute`` in the summary). Only on the virtual interface or a vcan channel (the factory checks):
never beside real drives.
"""

from __future__ import annotations

from typing import Any

from drivers.can_motor.config import DeployConfig
from drivers.can_motor.emulator.build import build_emulator
from drivers.can_motor.emulator.bus import DriveEmulator
from drivers.can_motor.master import CanMotorInterface
from drivers.sim_backend.build import PlantRobot, make_plant
from hal.types import FloatArray

#: the simulated arm's sub-step rate at least [Hz] (the SYNC rate if higher)
PLANT_RATE_HZ = 1000.0


class EmulatedCanMotor(CanMotorInterface):
    """``CanMotorInterface`` on drives emulated in this process; shutting it down stops them."""

    def __init__(self, config: DeployConfig, joint_names: list[str], robot: PlantRobot, q0: FloatArray,
                 **options: Any) -> None:
        plant = make_plant(robot, rate_hz=max(PLANT_RATE_HZ, config.rate_hz))
        self._emulator = build_emulator(config, plant, clock="sync", q0=q0).start(thread=False)
        self._emulated_bus = self._emulator.master_bus()
        super().__init__(config, joint_names, bus=self._emulated_bus, **options)

    @property
    def emulator(self) -> DriveEmulator:
        """The emulated drives (e.g. to inject a fault)."""
        return self._emulator

    def _shutdown(self) -> None:
        try:
            super()._shutdown()
        finally:
            self._emulated_bus.shutdown()
            self._emulator.stop()
