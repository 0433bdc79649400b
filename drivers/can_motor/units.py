"""Every conversion between SI joint units and CiA-402 drive units, in one place.

Drive units (CiA 402 defaults, factor group at 1):

- position (0x6064, 0x607A): encoder counts at the motor, INTEGER32;
- velocity (0x606C, 0x60FF): counts per second at the motor, INTEGER32;
- torque (0x6071, 0x6077) and max torque (0x6072): per mille (‰) of the motor's rated torque 0x6076,
  INTEGER16 (0x6072 UNSIGNED16); 0x6076 itself is in mN·m, UNSIGNED32;
- current (0x6078): per mille of the rated current 0x6075 (mA), INTEGER16.

Joint side (SI): rad, rad/s, N·m. With N the gear ratio (motor turns per joint turn), c the encoder
counts per motor turn, d = ±1 the direction and q₀ the zero offset (the joint angle at count 0)::

    q   = q₀ + d · 2π · counts / (c · N)
    q̇   = d · 2π · counts_per_s / (c · N)
    τ   = d · N · τ_rated · ‰ / 1000          (gear losses are not modelled)
    i   = τ_motor / k_t

Position and velocity round to the nearest count; torque rounds to the nearest ‰ and saturates at the
INTEGER16 range. The functions take scalars or numpy arrays (one entry per joint) and are real-time safe:
pure arithmetic; with ``out`` (a float array of the result's shape) they allocate nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.types import FloatArray

INT16_MAX = 32767
INT32_MAX = 2**31 - 1


@dataclass(frozen=True, slots=True)
class JointScaling:
    """How one joint's drive units relate to SI.

    Attributes:
        counts_per_rev: encoder counts per motor revolution (after quadrature).
        gear_ratio: motor revolutions per joint revolution (> 0).
        direction: +1 when a positive motor count is a positive joint angle, else -1.
        zero_offset: joint angle [rad] at encoder count 0.
        rated_torque: the motor's rated torque [N·m] (object 0x6076 holds it in mN·m).
        torque_constant: the motor's torque constant [N·m/A].
    """

    counts_per_rev: int
    gear_ratio: float
    direction: int = 1
    zero_offset: float = 0.0
    rated_torque: float = 1.0
    torque_constant: float = 0.1

    def __post_init__(self) -> None:
        if self.counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev must be > 0, got {self.counts_per_rev}")
        if not self.gear_ratio > 0:
            raise ValueError(f"gear_ratio must be > 0, got {self.gear_ratio}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction}")
        if not self.rated_torque > 0 or not self.torque_constant > 0:
            raise ValueError("rated_torque and torque_constant must be > 0")

    @property
    def rad_per_count(self) -> float:
        """Joint angle of one encoder count [rad], signed by the direction."""
        return self.direction * 2.0 * math.pi / (self.counts_per_rev * self.gear_ratio)

    @property
    def nm_per_permille(self) -> float:
        """Joint torque of 1 ‰ of rated motor torque [N·m], signed by the direction."""
        return self.direction * self.gear_ratio * self.rated_torque / 1000.0

    @property
    def rated_torque_mnm(self) -> int:
        """0x6076 rated torque [mN·m]."""
        return round(self.rated_torque * 1000.0)

    @property
    def rated_current_ma(self) -> int:
        """0x6075 rated current [mA] = rated torque / k_t."""
        return round(self.rated_torque / self.torque_constant * 1000.0)


@dataclass(frozen=True, slots=True)
class UnitTable:
    """The scalings of n joints as arrays, for the vectorised cyclic path."""

    rad_per_count: FloatArray
    zero_offset: FloatArray
    nm_per_permille: FloatArray

    @classmethod
    def of(cls, scalings: list[JointScaling]) -> UnitTable:
        return cls(
            rad_per_count=np.array([s.rad_per_count for s in scalings]),
            zero_offset=np.array([s.zero_offset for s in scalings]),
            nm_per_permille=np.array([s.nm_per_permille for s in scalings]),
        )


def _into(out: FloatArray | None, *operands: FloatArray | float) -> FloatArray:
    """``out``, or a new array of the operands' broadcast shape."""
    return np.empty(np.broadcast_shapes(*(np.shape(x) for x in operands))) if out is None else out


def _result(x: FloatArray) -> FloatArray:
    return x if x.ndim else x[()]  # a scalar for scalar operands


def _nearest(x: FloatArray, limit: int, low: int) -> FloatArray:
    """Round ``x`` in place to the nearest integer (half to even) and saturate it at [low, limit]."""
    np.rint(x, out=x)
    np.minimum(x, limit, out=x)
    return _result(np.maximum(x, low, out=x))


def counts_to_rad(counts: FloatArray | float, rad_per_count: FloatArray | float,
                  zero_offset: FloatArray | float, out: FloatArray | None = None) -> FloatArray:
    """Encoder counts → joint angle [rad] (into ``out`` when given, as every function here; the decoding
    functions then return ``out`` with no further Python call: the cyclic path decodes with them)."""
    if out is not None:
        np.multiply(counts, rad_per_count, out=out)
        return np.add(out, zero_offset, out=out)
    x = np.multiply(counts, rad_per_count, out=_into(None, counts, rad_per_count, zero_offset))
    return _result(np.add(x, zero_offset, out=x))


def rad_to_counts(q: FloatArray | float, rad_per_count: FloatArray | float,
                  zero_offset: FloatArray | float, out: FloatArray | None = None) -> FloatArray:
    """Joint angle [rad] → encoder counts (nearest, clipped to INTEGER32)."""
    x = np.subtract(q, zero_offset, out=_into(out, q, rad_per_count, zero_offset))
    return _nearest(np.divide(x, rad_per_count, out=x), INT32_MAX, -INT32_MAX - 1)


def _scaled(x: FloatArray | float, factor: FloatArray | float, out: FloatArray | None) -> FloatArray:
    """x · factor (into ``out`` when given)."""
    return _result(np.multiply(x, factor, out=_into(out, x, factor)))


def _quantised(x: FloatArray | float, factor: FloatArray | float, limit: int, low: int,
               out: FloatArray | None) -> FloatArray:
    """x / factor to the nearest integer, saturated at [low, limit] (into ``out`` when given)."""
    return _nearest(np.divide(x, factor, out=_into(out, x, factor)), limit, low)


def cps_to_rad_s(cps: FloatArray | float, rad_per_count: FloatArray | float,
                 out: FloatArray | None = None) -> FloatArray:
    """Counts per second → joint velocity [rad/s]."""
    return np.multiply(cps, rad_per_count, out=out) if out is not None else _scaled(cps, rad_per_count, None)


def rad_s_to_cps(dq: FloatArray | float, rad_per_count: FloatArray | float,
                 out: FloatArray | None = None) -> FloatArray:
    """Joint velocity [rad/s] → counts per second (nearest, clipped to INTEGER32)."""
    return _quantised(dq, rad_per_count, INT32_MAX, -INT32_MAX - 1, out)


def permille_to_nm(permille: FloatArray | float, nm_per_permille: FloatArray | float,
                   out: FloatArray | None = None) -> FloatArray:
    """Torque in ‰ of rated motor torque → joint torque [N·m]."""
    return np.multiply(permille, nm_per_permille, out=out) if out is not None else _scaled(permille, nm_per_permille,
                                                                                             None)


def nm_to_permille(tau: FloatArray | float, nm_per_permille: FloatArray | float,
                   out: FloatArray | None = None) -> FloatArray:
    """Joint torque [N·m] → ‰ of rated motor torque (nearest, saturated at ±32767)."""
    return _quantised(tau, nm_per_permille, INT16_MAX, -INT16_MAX, out)
