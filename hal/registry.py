"""Backends by name, imported lazily (like python-can's interface registry).

The simulator therefore needs neither python-can nor a CAN interface. ``register_driver`` lets a
plug-in add a name; the built-in names are ``"sim"`` and ``"can_motor"``.
"""

from __future__ import annotations

import importlib

from hal.errors import DriverNotFoundError
from hal.interface import JointInterface

_DRIVERS: dict[str, str] = {
    "sim": "drivers.sim_backend:SimJointInterface",
    "can_motor": "drivers.can_motor:CanMotorInterface",
}


def register_driver(name: str, target: str) -> None:
    """Register ``target`` (``"package.module:ClassName"``) under ``name``."""
    if ":" not in target:
        raise ValueError(f"driver target {target!r} must look like 'package.module:ClassName'")
    _DRIVERS[name] = target


def driver_names() -> list[str]:
    """The registered driver names, sorted."""
    return sorted(_DRIVERS)


def get_driver_class(name: str) -> type[JointInterface]:
    """Import and return the driver class registered as ``name``.

    Raises:
        DriverNotFoundError: the name is unknown, or its module cannot be imported (the message names
            both the driver and the missing module).
    """
    try:
        target = _DRIVERS[name]
    except KeyError:
        raise DriverNotFoundError(
            f"unknown driver {name!r}; known drivers: {', '.join(driver_names())}"
        ) from None
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DriverNotFoundError(
            f"driver {name!r} ({target}) cannot be imported: {exc}. "
            f"Is its dependency installed (pip install -e .)?"
        ) from exc
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, JointInterface)):
        raise DriverNotFoundError(f"driver {name!r}: {target} is not a JointInterface subclass")
    return cls
