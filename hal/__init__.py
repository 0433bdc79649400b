"""hal: the abstract joint interface, its data types, the driver registry (factories) and the exception tree.

Imports only numpy (and the standard library).
"""

from hal.errors import (
    CommTimeoutError,
    CommunicationError,
    ConfigError,
    DriverError,
    DriverNotFoundError,
    HalError,
    LifecycleError,
    SafetyError,
)
from hal.factory import DriverPlan, DriverRequest, JointsSpec, PositionQuantum
from hal.interface import JointInterface, Lifecycle
from hal.registry import DriverEntry, driver_entry, driver_names, get_factory, register_driver
from hal.types import CommandMode, JointCommand, JointState, JointStatus, WriteStatus

__all__ = [
    "CommTimeoutError",
    "CommandMode",
    "CommunicationError",
    "ConfigError",
    "DriverEntry",
    "DriverError",
    "DriverNotFoundError",
    "DriverPlan",
    "DriverRequest",
    "HalError",
    "JointCommand",
    "JointInterface",
    "JointState",
    "JointStatus",
    "JointsSpec",
    "Lifecycle",
    "LifecycleError",
    "PositionQuantum",
    "SafetyError",
    "WriteStatus",
    "driver_entry",
    "driver_names",
    "get_factory",
    "register_driver",
]
