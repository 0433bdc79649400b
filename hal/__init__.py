"""hal: the abstract joint interface, its data types and the project's exception tree.

Imports only numpy (and the standard library).
"""

from hal.errors import (
    CommTimeoutError,
    CommunicationError,
    ConfigError,
    DriverError,
    DriverNotFoundError,
    ExortError,
    LifecycleError,
    SafetyError,
)
from hal.interface import JointInterface, Lifecycle
from hal.registry import driver_names, get_driver_class, register_driver
from hal.types import CommandMode, JointCommand, JointState, JointStatus, WriteStatus

__all__ = [
    "CommTimeoutError",
    "CommandMode",
    "CommunicationError",
    "ConfigError",
    "DriverError",
    "DriverNotFoundError",
    "ExortError",
    "JointCommand",
    "JointInterface",
    "JointState",
    "JointStatus",
    "Lifecycle",
    "LifecycleError",
    "SafetyError",
    "WriteStatus",
    "driver_names",
    "get_driver_class",
    "register_driver",
]
