"""CANopen CiA-402 drives over python-can: the hal driver ``CanMotorInterface`` and the drive emulator.

Modules: ``units`` (all conversions), ``cia402`` (power state machine tables), ``pdo`` (PDO layouts and
their struct formats), ``objects`` (object indices, COB-IDs), ``emcy``, ``bus_state``, ``config`` (the
deploy configuration's data objects), ``capture`` (``--can-log``), ``busload``; the master, one module per
CANopen service behind the facade ``master``: ``link`` (the shared bus), ``bringup``, ``heartbeat``,
``cyclic``, ``power``; and ``emulator/`` (the drive emulator on the simulated plant).

``CanMotorInterface`` is imported on first use, so that loading a deploy config needs neither
python-can nor canopen.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from drivers.can_motor.master import CanMotorInterface

__all__ = ["CanMotorInterface"]


def __getattr__(name: str) -> type[CanMotorInterface]:
    if name == "CanMotorInterface":
        from drivers.can_motor.master import CanMotorInterface

        return CanMotorInterface
    raise AttributeError(f"module 'drivers.can_motor' has no attribute {name!r}")
