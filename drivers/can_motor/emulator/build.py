"""The drive emulator of a deploy config: one emulated drive per configured drive, tuned on the plant.

The only module of ``drivers.can_motor`` that needs Pinocchio (the joint inertia that tunes the drives'
velocity loops). Not real-time: it runs once, before the emulator starts.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from drivers.can_motor.config import BusConfig, DeployConfig
from drivers.can_motor.emulator.bus import DriveEmulator, EmulatorClock
from drivers.can_motor.emulator.drive import EmulatedDrive
from drivers.can_motor.emulator.tuning import DriveTuning
from drivers.can_motor.timebase import HOST_TIME, TimeBase
from drivers.sim_backend.plant import Plant
from hal.types import FloatArray


def build_emulator(config: DeployConfig, plant: Plant, *, clock: EmulatorClock = "sync",
                   q0: FloatArray | None = None, bus_config: BusConfig | None = None,
                   bandwidth_hz: float = 25.0, timebase: TimeBase = HOST_TIME) -> DriveEmulator:
    """Emulated drives for every drive of a deploy config (same node ids, scalings, EDS files and the shape of
    each drive's profile), on ``timebase`` (``DriveEmulator``).

    The drives' internal velocity loops are tuned to ``bandwidth_hz`` on the plant's joint inertia at q0.
    """
    q = np.zeros(plant.n) if q0 is None else np.asarray(q0, dtype=float)
    plant.reset(q, np.zeros(plant.n))
    inertia = np.diag(pin.crba(plant.model, plant.data, q))
    drives: list[EmulatedDrive] = []
    emulator = DriveEmulator(bus_config or config.bus, drives, plant, period_s=config.period_s, clock=clock, q0=q,
                             timebase=timebase)
    for j, d in enumerate(config.drives):
        drives.append(EmulatedDrive(d.node_id, j, d.scaling, DriveTuning.for_inertia(float(inertia[j]), bandwidth_hz),
                                    d.eds, emulator, d.profile))
    emulator.by_id = {d.id: d for d in drives}
    emulator.measure()
    return emulator
