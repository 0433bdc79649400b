"""exort's errors: the one exception tree lives in ``hal.errors`` (see its docstring) and is re-exported here."""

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

__all__ = [
    "CommTimeoutError",
    "CommunicationError",
    "ConfigError",
    "DriverError",
    "DriverNotFoundError",
    "ExortError",
    "LifecycleError",
    "SafetyError",
]
