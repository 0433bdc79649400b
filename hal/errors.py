"""The one exception tree of the project.

``hal`` owns it because it is the bottom of the dependency chain (``hal`` <- {``safety``, ``drivers``}
<- ``exort``), so its root is named for hal. Exceptions are for configuration, start-up and programming
errors. The real-time path never raises: it returns status values that the safety supervisor acts on.

::

    HalError
    ├── ConfigError (ValueError)            a file, key or value is wrong; names the file and the key
    ├── LifecycleError (RuntimeError)       a hal call in the wrong lifecycle state
    ├── DriverError                         a backend could not be found, imported or talked to
    │   ├── DriverNotFoundError (LookupError)
    │   └── CommunicationError              bus-level failure (CAN, SDO abort, lost node)
    │       └── CommTimeoutError (TimeoutError)
    └── SafetyError                         a refused state transition or reset
"""

from __future__ import annotations


class HalError(Exception):
    """Base of every error exort raises on purpose."""


class ConfigError(HalError, ValueError):
    """A configuration file, key or value is invalid.

    The message names the file and the key (``file: key: what is wrong``) so that the CLI can print it
    as one line without a traceback.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        self.file = file
        self.key = key
        parts = [p for p in (file, key) if p]
        super().__init__(": ".join([*parts, message]))


class LifecycleError(HalError, RuntimeError):
    """A ``JointInterface`` method was called in a lifecycle state that does not allow it."""


class DriverError(HalError):
    """A hardware or simulation backend failed."""


class DriverNotFoundError(DriverError, LookupError):
    """No driver is registered under a name, or its module could not be imported."""


class CommunicationError(DriverError):
    """A bus-level failure: lost node, SDO abort, bus-off."""


class CommTimeoutError(CommunicationError, TimeoutError):
    """A bus exchange did not complete within its timeout."""


class SafetyError(HalError):
    """A safety state machine refused a request (a transition, or a reset while a cause persists)."""
