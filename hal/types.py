"""Plain data objects that cross the joint interface.

Units are SI: rad, rad/s, rad/s², N·m, s; ``stamp_ns`` is ``time.monotonic_ns()`` (or simulated time in
ns under lockstep). Vectors are float64 numpy arrays of shape (n,) in the robot config's joint order.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class CommandMode(enum.Enum):
    """What ``JointCommand.values`` means: torque [N·m], velocity [rad/s] or position [rad]."""

    TORQUE = "torque"
    VELOCITY = "velocity"
    POSITION = "position"


class JointStatus(enum.IntFlag):
    """Per-joint status flags set by a driver in ``JointState.status``. ``OK`` (0) means healthy."""

    OK = 0
    STALE = 1  # no fresh sample this cycle (missing TPDO, frozen sensor)
    COMM_LOST = 2  # heartbeat timeout or node silent
    DRIVE_FAULT = 4  # the drive reports a fault (CiA-402 FAULT, EMCY)
    NOT_ENABLED = 8  # the drive is not in OPERATION ENABLED
    BRAKE_ENGAGED = 16  # the holding brake is engaged
    LIMIT = 32  # the drive reports an internal limit active (torque limit reached)
    NOT_FOLLOWING = 64  # enabled, but the drive does not follow the command (CiA-402 statusword bit 12 or 4)


class WriteStatus(enum.Enum):
    """What ``JointInterface.write`` did. The real-time path returns this instead of raising."""

    OK = "ok"
    REJECTED_NONFINITE = "rejected_nonfinite"  # a NaN/inf value: nothing was sent, torque off requested
    DRIVER_ERROR = "driver_error"  # the backend could not send (bus error)


@dataclass(slots=True)
class JointState:
    """The measured state of n joints at one instant.

    Attributes:
        q: position [rad].
        dq: velocity [rad/s].
        ddq: acceleration estimate [rad/s²] (NaN-free; drivers that cannot estimate it give zeros).
        tau: measured (or applied) joint torque [N·m].
        stamp_ns: sample time [ns] on the monotonic clock (simulated clock under lockstep).
        status: per-joint ``JointStatus`` flags, uint32 array of shape (n,).
        tau_interaction: interaction torque [N·m] the person applies to each joint, positive along the joint's
            axis: a driver with an interaction sensor fills it (an F/T cuff sensor: τ = Jᵀ W,
            ``drivers.ft_cuff``); None means no such sensor, and the loop fills it with its estimate
            (``exort.interaction.momentum_observer``, which takes a joint torque sensor's ``tau`` as the
            link-side torque: ``JointInterface.joint_torque_sensor``).

    Ownership: a driver may rewrite the state it returned, arrays included, at its next read (the simulator
    does: no allocation per cycle); a caller that keeps a state past the next read keeps ``copy()``.
    """

    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    tau: FloatArray
    stamp_ns: int
    status: NDArray[np.uint32]
    tau_interaction: FloatArray | None = None

    @classmethod
    def zeros(cls, n: int) -> JointState:
        """A state of n joints at rest at zero, stamped 0, all joints OK."""
        z = np.zeros(n)
        return cls(z.copy(), z.copy(), z.copy(), z.copy(), 0, np.zeros(n, dtype=np.uint32))

    def copy(self) -> JointState:
        """A deep copy (allocates; not for the real-time path)."""
        return JointState(
            self.q.copy(), self.dq.copy(), self.ddq.copy(), self.tau.copy(), self.stamp_ns, self.status.copy(),
            None if self.tau_interaction is None else self.tau_interaction.copy(),
        )

    @property
    def healthy(self) -> bool:
        """True when every joint's status is OK or only BRAKE_ENGAGED."""
        return not bool(np.any(self.status & ~np.uint32(JointStatus.BRAKE_ENGAGED)))


@dataclass(slots=True)
class JointCommand:
    """A command for n joints.

    Attributes:
        values: per-joint target, in the unit of ``mode`` (N·m, rad/s or rad).
        mode: the command mode; must be one the driver supports.
        brake: True engages every joint's holding brake and switches the actuator torque off (stop
            categories 0 and 1); ``values`` are then ignored.
    """

    values: FloatArray
    mode: CommandMode = CommandMode.TORQUE
    brake: bool = False

    @classmethod
    def torque_off(cls, n: int) -> JointCommand:
        """Zero torque with the brakes engaged."""
        return cls(np.zeros(n), CommandMode.TORQUE, brake=True)
