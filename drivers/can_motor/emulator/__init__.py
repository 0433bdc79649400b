"""The CiA-402 drive emulator: N emulated drives on one python-can bus, moving the simulated plant.

Modules: ``dictionary`` (object dictionary, SDO access, PDO configuration rules), ``drive`` (one drive:
NMT, power state machine, modes, faults), ``frames`` (the transmit path with the injected bus faults),
``bus`` (``DriveEmulator``: the thread, dispatch, timers, the plant's clock), ``build``
(``build_emulator`` from a deploy config) and ``in_process`` (the master on drives emulated in its own
process, ``exort run --emulate``). The only part of ``drivers.can_motor`` that imports pinocchio or
``drivers.sim_backend``: the driver imports it only under ``--emulate`` (``factory``, lazily).
"""

from __future__ import annotations

from drivers.can_motor.emulator.build import build_emulator
from drivers.can_motor.emulator.bus import IDLE_WAKE_S, DriveEmulator, EmulatorClock
from drivers.can_motor.emulator.drive import EmulatedDrive
from drivers.can_motor.emulator.faults import Fault
from drivers.can_motor.emulator.frames import Counters
from drivers.can_motor.emulator.tuning import DriveTuning

__all__ = ["IDLE_WAKE_S", "Counters", "DriveEmulator", "DriveTuning", "EmulatedDrive", "EmulatorClock", "Fault",
           "build_emulator"]
