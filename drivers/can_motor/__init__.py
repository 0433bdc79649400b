"""CANopen CiA-402 drives over python-can: the hal driver ``CanMotorInterface`` (registered as
``"can_motor"``) and the drive emulator.

Modules: ``units`` (all conversions), ``cia402`` (power state machine tables), ``pdo`` (PDO layouts and
their struct formats), ``objects`` (object indices, COB-IDs), ``emcy``, ``bus_state``, ``config`` (the
deploy configuration's data objects), ``deploy`` (reading it), ``busload`` (its bus-load plan), ``factory``
(the registry's factory), ``capture`` (``--can-log``); the master, one module per CANopen service behind
the facade ``master``: ``link`` (the shared bus), ``bringup``, ``heartbeat``, ``cyclic``, ``power``; and
``emulator/`` (the drive emulator on the simulated plant).

``CanMotorInterface`` is imported on first use, so that loading a deploy config needs neither
python-can nor canopen.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from drivers.can_motor.master import CanMotorInterface

from hal.registry import register_driver

__all__ = ["CanMotorInterface"]

register_driver("can_motor", "drivers.can_motor.factory:plan_can_motor", deploy_hint=(
    "a CAN deploy config in configs/deploy, e.g. exo5_vcan_500hz; for emulated drives start `exort emulate CONFIG` "
    "on vcan first, or add --emulate (drives emulated in this process, default exo5_virtual)"))


def __getattr__(name: str) -> type[CanMotorInterface]:
    if name == "CanMotorInterface":
        from drivers.can_motor.master import CanMotorInterface

        return CanMotorInterface
    raise AttributeError(f"module 'drivers.can_motor' has no attribute {name!r}")
