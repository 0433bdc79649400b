"""The reference a controller tracks, and the protocol of anything that produces one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hal.types import FloatArray, JointState


@dataclass(slots=True)
class Reference:
    """Desired joint motion at one instant: q_d [rad], q̇_d [rad/s], q̈_d [rad/s²], q⃛_d [rad/s³].

    The dynamic sliding-mode controllers need the jerk ``dddq``.
    """

    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    dddq: FloatArray

    @classmethod
    def hold(cls, q: FloatArray) -> Reference:
        """Stand still at q."""
        z = np.zeros_like(q, dtype=float)
        return cls(np.array(q, dtype=float), z, z.copy(), z.copy())


class ReferenceSource(Protocol):
    """Produces one Reference per control cycle.

    ``start(q, dq)`` is called once before the first cycle with the measured state (a session starts
    with a smooth move from wherever the arm is). ``next(dt)`` advances by dt [s] and returns the
    reference for the new time; it is called in the control cycle, so it must be real-time safe.
    ``done`` is True once the reference has nothing more to do.

    With defaults (sources subclass ``ReferenceSource`` to inherit them): ``progress``, the (exercise,
    repetition, segment) indices for telemetry, (-1, -1, -1) when the source has none; ``motion_limits``,
    the per-joint velocity, acceleration and jerk limits [rad/s, rad/s², rad/s³] a move back onto the
    reference respects, None when the source sets none; ``observe(state)``, called in the control cycle
    before ``next`` with the measured state (an interaction mode reads ``state.tau_interaction``), a no-op;
    ``mode_torque``, an interaction mode's torque on its virtual arm [N·m] for telemetry, None without one.
    """

    def start(self, q: FloatArray, dq: FloatArray) -> Reference: ...

    def next(self, dt: float) -> Reference: ...

    @property
    def done(self) -> bool: ...

    @property
    def progress(self) -> tuple[int, int, int]:
        return (-1, -1, -1)

    @property
    def motion_limits(self) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        return None

    def observe(self, state: JointState) -> None:
        return None

    @property
    def mode_torque(self) -> FloatArray | None:
        return None
