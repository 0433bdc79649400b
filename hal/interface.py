"""The abstract joint interface every backend implements.

Lifecycle (as in ros2_control's hardware components)::

    UNCONFIGURED --configure()--> INACTIVE --activate()--> ACTIVE
         ^                          |   ^                    |
         |                          |   +---deactivate()-----+
         +------ (no way back) ---- +
    any state --shutdown()--> FINALIZED   (idempotent; also on leaving a ``with`` block)

- ``configure()``: talk to the hardware (or build the plant), read the initial state. Commands refused.
- ``activate()``: power on, brakes released, commands accepted.
- ``deactivate()``: torque off, brakes engaged; ``read()`` still works.
- ``shutdown()``: release every resource. Safe to call twice.

``read()`` works in INACTIVE and ACTIVE; ``write()`` only in ACTIVE. Calling either in another state is a
programming error and raises ``LifecycleError`` (these checks are a comparison of an enum: real-time safe).
A wrong shape raises ``ValueError``. A non-finite command value is never sent: ``write()`` sends a
torque-off-with-brakes command instead and returns ``WriteStatus.REJECTED_NONFINITE``, so that the
real-time path never raises for a bad value.

Drivers implement ``_configure``, ``_activate``, ``_deactivate``, ``_shutdown``, ``_read`` and ``_write``;
the public methods here own the checks (like python-can's ``BusABC.recv`` over ``_recv_internal``).
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from types import TracebackType
from typing import ClassVar

import numpy as np

from hal.errors import LifecycleError
from hal.types import CommandMode, JointCommand, JointState, WriteStatus


class Lifecycle(enum.Enum):
    """The hardware lifecycle states."""

    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FINALIZED = "finalized"


# the states ``read`` and ``write`` check every cycle, as module globals: on Python 3.11 an enum member by
# attribute goes through EnumType's ``__getattr__`` hook (about 0.1 µs), a global lookup costs a tenth of that
_ACTIVE, _INACTIVE = Lifecycle.ACTIVE, Lifecycle.INACTIVE


class JointInterface(ABC):
    """n joints behind one backend. See the module docstring for the lifecycle.

    Subclasses set ``supported_modes`` and pass ``joint_names`` to ``__init__``. ``joint_torque_sensor``
    says, per joint, whether ``JointState.tau`` is a link-side joint torque sensor's reading (the torque the
    link gets, the joint's friction already behind it) rather than the drive's motor torque; a driver sets
    it from its config (all False by default). The interaction observer leaves such a joint's friction out.
    """

    supported_modes: ClassVar[frozenset[CommandMode]] = frozenset({CommandMode.TORQUE})

    def __init__(self, joint_names: list[str]) -> None:
        self.joint_names = list(joint_names)
        self.n = len(self.joint_names)
        self.lifecycle = Lifecycle.UNCONFIGURED
        self.joint_torque_sensor = [False] * self.n
        self._torque_off = JointCommand.torque_off(self.n)
        self._shape = (self.n,)  # write()'s shape check, built once
        self._finite = np.zeros(self.n, dtype=bool)  # write()'s NaN check: compared as bytes with all True
        self._all_finite = np.ones(self.n, dtype=bool).tobytes()
        # write()'s mode check, cheap: the one mode compared by identity (an Enum hash is a Python call)
        self._fast_mode = CommandMode.TORQUE if CommandMode.TORQUE in self.supported_modes else None

    # ---- lifecycle -------------------------------------------------------------------------------
    def configure(self) -> None:
        """UNCONFIGURED -> INACTIVE: connect and read the initial state."""
        self._require("configure", Lifecycle.UNCONFIGURED)
        self._configure()
        self.lifecycle = Lifecycle.INACTIVE

    def activate(self) -> None:
        """INACTIVE -> ACTIVE: power on, release brakes, accept commands."""
        self._require("activate", Lifecycle.INACTIVE)
        self._activate()
        self.lifecycle = Lifecycle.ACTIVE

    def deactivate(self) -> None:
        """ACTIVE -> INACTIVE: torque off, brakes engaged."""
        self._require("deactivate", Lifecycle.ACTIVE)
        self._deactivate()
        self.lifecycle = Lifecycle.INACTIVE

    def shutdown(self) -> None:
        """Any state -> FINALIZED. Deactivates first when active. Idempotent."""
        if self.lifecycle is Lifecycle.FINALIZED:
            return
        try:
            if self.lifecycle is Lifecycle.ACTIVE:
                self._deactivate()
        finally:
            self.lifecycle = Lifecycle.FINALIZED
            self._shutdown()

    def __enter__(self) -> JointInterface:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.shutdown()

    # ---- cyclic path -----------------------------------------------------------------------------
    def read(self) -> JointState:
        """The latest joint state. Real-time safe. Allowed in INACTIVE and ACTIVE."""
        if self.lifecycle is not _ACTIVE and self.lifecycle is not _INACTIVE:
            raise LifecycleError(
                f"read() needs the interface inactive or active; it is {self.lifecycle.value}"
                + (" (call configure() first)" if self.lifecycle is Lifecycle.UNCONFIGURED else "")
            )
        return self._read()

    def write(self, command: JointCommand) -> WriteStatus:
        """Send one command. Real-time safe; returns a status instead of raising for bad values."""
        if self.lifecycle is not _ACTIVE:
            raise LifecycleError(
                f"write() needs the interface active; it is {self.lifecycle.value}"
                + (" (call activate() first)" if self.lifecycle is not Lifecycle.FINALIZED else "")
            )
        values = command.values
        if values.shape != self._shape:
            raise ValueError(f"command has shape {values.shape}; this interface has {self.n} joints")
        if command.mode is not self._fast_mode and command.mode not in self.supported_modes:
            raise ValueError(
                f"{type(self).__name__} does not support {command.mode.value} commands; "
                f"it supports {sorted(m.value for m in self.supported_modes)}"
            )
        if not command.brake and np.isfinite(values, self._finite).tobytes() != self._all_finite:
            self._write(self._torque_off)
            return WriteStatus.REJECTED_NONFINITE
        return self._write(command)

    # ---- operator actions and reports (not real-time; drivers override what they have) --------------
    def reset_faults(self) -> int:
        """Ask every actuator in a fault for a fault reset (an operator's reset does, before the supervisor's
        RESET); returns how many were asked. Any thread. Default: 0, nothing to reset."""
        return 0

    @property
    def faulted(self) -> bool:
        """True while an actuator reports a fault, as last read (default: never)."""
        return False

    def persisting(self) -> list[str]:
        """What no reset clears, each named for the operator (default: nothing). Any thread."""
        return []

    def summary(self) -> dict[str, object]:
        """The driver's section of a session summary: counters, states, recent events (default: none)."""
        return {}

    # ---- to implement ------------------------------------------------------------------------------
    @abstractmethod
    def _configure(self) -> None: ...

    def _activate(self) -> None:  # noqa: B027 - optional hook
        """Release brakes and enable the actuators (default: nothing to do)."""

    def _deactivate(self) -> None:
        """Torque off with brakes (default: send the torque-off command)."""
        self._write(self._torque_off)

    def _shutdown(self) -> None:  # noqa: B027 - optional hook
        """Release resources (default: nothing to do)."""

    @abstractmethod
    def _read(self) -> JointState: ...

    @abstractmethod
    def _write(self, command: JointCommand) -> WriteStatus: ...

    # ---- helpers -----------------------------------------------------------------------------------
    def _require(self, call: str, state: Lifecycle) -> None:
        if self.lifecycle is not state:
            raise LifecycleError(f"{call}() needs the interface {state.value}; it is {self.lifecycle.value}")
