"""Per-joint safety limits, their vectorised form, and the violation messages.

``JointLimits`` is one joint's data (like ros2_control's ``JointLimits``): mechanical position limits,
the patient's range of motion (tighter, from the patient profile) with a soft margin, velocity, peak and
continuous torque with an i²t thermal budget, and torque rate. ``LimitSet`` stacks n of them into the
float64 arrays the monitors and the limiter compare against every cycle.

Units: rad, rad/s, N·m, N·m/s, s.

Messages are built off the control cycle (by the event-log writer or on an operator request): a message
names the joint, the value, the limit and a likely cause.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hal.errors import ConfigError
from hal.types import FloatArray


@dataclass(frozen=True, slots=True)
class JointLimits:
    """One joint's limits.

    Attributes:
        name: the joint's name (as in the robot config).
        position_min, position_max: mechanical limits [rad].
        rom_min, rom_max: the patient's range of motion [rad], inside the mechanical limits.
        rom_margin: soft margin [rad] beyond the range of motion that a measured position may reach
            (tracking overshoot, sensor noise) before the range-of-motion monitor trips. Clipped so that
            the margin never reaches past the mechanical limits.
        velocity_max: over-speed threshold [rad/s].
        torque_peak: the most torque ever written [N·m].
        torque_continuous: the torque the actuator sustains indefinitely [N·m].
        thermal_time_at_peak: the i²t budget, as the time [s] the actuator may hold peak torque from cold
            before the limiter folds back to the continuous torque.
        torque_rate_max: the most torque change per second ever written [N·m/s].
    """

    name: str
    position_min: float
    position_max: float
    rom_min: float
    rom_max: float
    rom_margin: float
    velocity_max: float
    torque_peak: float
    torque_continuous: float
    thermal_time_at_peak: float
    torque_rate_max: float

    def __post_init__(self) -> None:
        checks = [
            (self.position_min < self.position_max, "position_min must be below position_max"),
            (
                self.position_min <= self.rom_min < self.rom_max <= self.position_max,
                f"range of motion [{self.rom_min}, {self.rom_max}] rad must lie inside the mechanical limits "
                f"[{self.position_min}, {self.position_max}] rad",
            ),
            (self.rom_margin >= 0, "rom_margin must be >= 0"),
            (self.velocity_max > 0, "velocity_max must be > 0"),
            (0 < self.torque_continuous < self.torque_peak, "need 0 < torque_continuous < torque_peak (i²t)"),
            (self.thermal_time_at_peak > 0, "thermal_time_at_peak must be > 0"),
            (self.torque_rate_max > 0, "torque_rate_max must be > 0"),
        ]
        values = [
            self.position_min, self.position_max, self.rom_min, self.rom_max, self.rom_margin,
            self.velocity_max, self.torque_peak, self.torque_continuous, self.thermal_time_at_peak,
            self.torque_rate_max,
        ]
        if not all(np.isfinite(values)):
            raise ConfigError(f"joint {self.name}: every limit must be finite")
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"joint {self.name}: {message}")

    @property
    def rom_trip_min(self) -> float:
        """Lower trip point of the range-of-motion monitor [rad]: rom_min − margin, not past the mechanics."""
        return max(self.rom_min - self.rom_margin, self.position_min)

    @property
    def rom_trip_max(self) -> float:
        """Upper trip point of the range-of-motion monitor [rad]."""
        return min(self.rom_max + self.rom_margin, self.position_max)

    @property
    def thermal_budget(self) -> float:
        """The i²t budget [N²·m²·s]: ∫(τ² − τ_c²) dt allowed before fold-back (peak for thermal_time_at_peak)."""
        return (self.torque_peak**2 - self.torque_continuous**2) * self.thermal_time_at_peak


class Check(enum.Enum):
    """Which comparison a violation is about: the unit and a likely cause, for the message."""

    ROM = ("position", "rad", "the range of motion (with its soft margin)", "the patient moved or was pushed "
           "past their range, or the controller overshot")
    HARD_LIMIT = ("position", "rad", "the mechanical limit", "encoder or homing error, or a runaway")
    OVERSPEED = ("velocity", "rad/s", "the velocity limit", "runaway controller, unstable gains or an external "
                 "impact")
    SATURATION = ("torque", "N·m", "the peak torque (sustained)", "the patient resisting, a blocked joint, or "
                  "a model far from the plant")
    TORQUE_RATE = ("torque rate", "N·m/s", "the torque-rate jump threshold", "a controller step (gain "
                   "switch, chattering or a reset)")
    TRACKING = ("tracking error", "rad", "the tracking-error bound", "the patient resisting, or a runaway")
    THERMAL = ("i²t", "N²·m²·s", "the thermal budget", "torque above the continuous rating held too long "
               "(heavy load or a patient resisting)")

    def __init__(self, quantity: str, unit: str, limit_name: str, cause: str) -> None:
        self.quantity = quantity
        self.unit = unit
        self.limit_name = limit_name
        self.cause = cause


def violation_message(check: Check, joint: str, value: float, limit: float) -> str:
    """One line naming the joint, the value, the limit and a likely cause. Allocates: not in the cycle.

    The value and the limit get 4 significant digits, or as many more as it takes to tell them apart (a
    monitor trips on the first sample past its limit, often within 0.01 % of it).
    """
    digits = 4
    while digits < 12 and f"{value:.{digits}g}" == f"{limit:.{digits}g}" and value != limit:
        digits += 1
    return (
        f"{joint}: {check.quantity} {value:.{digits}g} {check.unit} is beyond {check.limit_name} "
        f"{limit:.{digits}g} {check.unit}; likely cause: {check.cause}"
    )


class LimitSet:
    """n joints' limits as float64 arrays of shape (n,), in joint order. Built once at start-up.

    Attributes mirror ``JointLimits`` (``rom_lo``/``rom_hi`` are the trip points including the margin).
    """

    def __init__(self, joints: Sequence[JointLimits]) -> None:
        if not joints:
            raise ConfigError("a LimitSet needs at least one joint")
        self.joints = tuple(joints)
        self.names = [j.name for j in joints]
        self.n = len(joints)

        def col(attr: str) -> FloatArray:
            return np.array([getattr(j, attr) for j in joints], dtype=float)

        self.position_min = col("position_min")
        self.position_max = col("position_max")
        self.rom_min = col("rom_min")
        self.rom_max = col("rom_max")
        self.rom_lo = col("rom_trip_min")
        self.rom_hi = col("rom_trip_max")
        self.velocity_max = col("velocity_max")
        self.torque_peak = col("torque_peak")
        self.torque_continuous = col("torque_continuous")
        self.thermal_budget = col("thermal_budget")
        self.torque_rate_max = col("torque_rate_max")

    @classmethod
    def from_arrays(
        cls,
        names: Sequence[str],
        *,
        position_limits: FloatArray,
        rom: FloatArray | None,
        rom_margin: float | FloatArray,
        velocity_max: FloatArray,
        torque_peak: FloatArray,
        torque_continuous: FloatArray,
        thermal_time_at_peak: float | FloatArray,
        torque_rate_max: FloatArray,
    ) -> LimitSet:
        """Build from per-joint arrays (position_limits and rom of shape (n, 2); rom None = the mechanics)."""
        n = len(names)
        pos = np.asarray(position_limits, dtype=float).reshape(n, 2)
        r = pos if rom is None else np.asarray(rom, dtype=float).reshape(n, 2)
        margin = np.broadcast_to(np.asarray(rom_margin, dtype=float), (n,))
        thermal = np.broadcast_to(np.asarray(thermal_time_at_peak, dtype=float), (n,))
        return cls([
            JointLimits(
                name=names[i],
                position_min=float(pos[i, 0]),
                position_max=float(pos[i, 1]),
                rom_min=float(r[i, 0]),
                rom_max=float(r[i, 1]),
                rom_margin=float(margin[i]),
                velocity_max=float(velocity_max[i]),
                torque_peak=float(torque_peak[i]),
                torque_continuous=float(torque_continuous[i]),
                thermal_time_at_peak=float(thermal[i]),
                torque_rate_max=float(torque_rate_max[i]),
            )
            for i in range(n)
        ])
