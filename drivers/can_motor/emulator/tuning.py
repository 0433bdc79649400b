"""The gains of an emulated drive's internal loops (velocity PI, position P), joint side."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class DriveTuning:
    """The drive's internal loops, joint side: velocity PI [N·m·s/rad], [N·m/rad]; position P [1/s]."""

    kv: float
    ki: float
    kp: float

    @classmethod
    def for_inertia(cls, inertia: float, bandwidth_hz: float = 25.0) -> DriveTuning:
        """A velocity loop of the given bandwidth on inertia [kg·m²], position loop 4× slower."""
        w = 2.0 * 3.141592653589793 * bandwidth_hz
        return cls(kv=inertia * w, ki=inertia * w * w / 4.0, kp=w / 4.0)
