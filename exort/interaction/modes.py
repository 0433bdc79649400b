"""Interaction modes: the reference the inner tracking law follows, shaped by the patient's torque.

Every interactive mode is an admittance around the inner tracking law, as ros2_control's
admittance_controller wraps an inner position loop. A virtual arm (q_v, q̇_v) obeys

    M_v q̈_v + D_v q̇_v = τ_int + τ_env(q_v, q̇_v, ref) + τ_wall(q_v, q̇_v)

and the inner law (the ADTSMC by default) tracks it. The safety layer limits the inner law's torque
as in any session. τ_int is the patient's torque (sensor or ``momentum_observer``). τ_env is the
mode's environment:

- ``transparent``: 0, so the patient moves the arm freely;
- ``weight_support``: −(1 − f)·g(q_v), so the patient carries the share 1 − f of the arm's weight;
- ``resistive``: −K(q_v − q_0) − B q̇_v, an elastic and viscous resistance;
- ``active_assisted``: −k·dz(q_v − q_d, tunnel) − B_a(q̇_v − q̇_d), help only outside a tunnel around
  the path, with the gain adapted across repetitions (Emken & Reinkensmeyer):
  k ← forgetting·k + learning·(mean excess error of the repetition).

``passive`` returns the reference unchanged. τ_wall is a soft wall a ``wall_margin`` inside the
patient's range of motion: a spring and damper that push back before the safety monitor's hard trip.
Integration: semi-implicit Euler at the control period, the walls and the step in one compiled call
(``_admittance``). Units: rad, rad/s, rad/s², N·m, kg·m², N·m·s/rad, N·m/rad. Real-time: ``shape``
evaluates the environment (a few numpy operations), makes that one call and allocates only its result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import float64, njit, void

from exort.trajectory.reference import Reference
from hal.types import FloatArray

#: the interaction modes, by the name a session file gives
MODE_NAMES = ("passive", "active_assisted", "transparent", "weight_support", "resistive")

Gravity = Callable[[FloatArray], FloatArray]

_V = float64[:]


@njit(void(_V, _V, _V, _V, _V, _V, _V, _V, float64, float64, float64, float64[:, :]), cache=True, nogil=True,
      error_model="numpy")
def _admittance(q: FloatArray, dq: FloatArray, ddq_prev: FloatArray, tau_ext: FloatArray, inertia: FloatArray,
                damping: FloatArray, lo: FloatArray, hi: FloatArray, k_wall: float, d_wall: float, dt: float,
                out: FloatArray) -> None:
    """One virtual-arm sample into ``out`` rows [q, q̇, q̈, q⃛, τ_wall]: the walls' torque and q̈ at (q, q̇)
    under τ_ext = τ_int + τ_env, then (dt > 0) a semi-implicit Euler step of dt and the jerk."""
    for i in range(q.shape[0]):
        depth = q[i] - min(max(q[i], lo[i]), hi[i])  # > 0 beyond the upper wall, < 0 beyond the lower one
        wall = -k_wall * depth - (d_wall * dq[i] if depth != 0.0 else 0.0)
        a = (tau_ext[i] + wall - damping[i] * dq[i]) / inertia[i]
        v = dq[i] + dt * a
        out[0, i] = q[i] + dt * v
        out[1, i] = v
        out[2, i] = a
        out[3, i] = (a - ddq_prev[i]) / dt if dt > 0.0 else 0.0
        out[4, i] = wall


@dataclass(frozen=True)
class VirtualArm:
    """The admittance's virtual dynamics and soft walls, per joint.

    Attributes:
        inertia: M_v [kg·m²], > 0.
        damping: D_v [N·m·s/rad], ≥ 0.
        range_of_motion: (n, 2) lower and upper limits [rad] of the patient.
        wall_margin: the walls start this far inside the range [rad].
        wall_stiffness: K_w [N·m/rad]; wall_damping: [N·m·s/rad], acting inside a wall only.
    """

    inertia: FloatArray
    damping: FloatArray
    range_of_motion: FloatArray
    wall_margin: float = 0.05
    wall_stiffness: float = 200.0
    wall_damping: float = 5.0
    _walls: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        bounds = (self.range_of_motion[:, 0] + self.wall_margin, self.range_of_motion[:, 1] - self.wall_margin)
        object.__setattr__(self, "_walls", bounds)  # where the walls start [rad], computed once

    def sample(self, q: FloatArray, dq: FloatArray, ddq_prev: FloatArray, tau_ext: FloatArray, dt: float) -> FloatArray:
        """(5, n) rows [q, q̇, q̈, q⃛, τ_wall] of the virtual arm at (q, q̇) under τ_ext [N·m] (the patient's and
        the environment's torque), stepped by dt [s] (dt = 0: q, q̇ unchanged, jerk 0). A fresh array."""
        out = np.empty((5, len(q)))
        lo, hi = self._walls
        _admittance(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), np.asarray(ddq_prev, dtype=float),
                    np.asarray(tau_ext, dtype=float), self.inertia, self.damping, lo, hi, float(self.wall_stiffness),
                    float(self.wall_damping), dt, out)
        return out


class InteractionMode:
    """``passive``: the reference as the session plays it. The base of every mode.

    ``reset(q, ref)`` before the first cycle; ``shape(ref, tau_int, dt)`` every cycle returns the reference
    the inner law tracks; ``end_repetition(index)`` when the session's repetition ``index`` ends.
    """

    name = "passive"

    def reset(self, q: FloatArray, ref: Reference) -> None:
        """Start from the measured pose q [rad]."""

    def shape(self, ref: Reference, tau_int: FloatArray, dt: float) -> Reference:
        """The reference to track this cycle (passive: ``ref`` itself)."""
        return ref

    def end_repetition(self, index: int) -> None:
        """The session's repetition ``index`` has ended (adaptive modes update here)."""

    def begin_segment(self, start: FloatArray, goal: FloatArray) -> None:
        """The session's path now runs from ``start`` to ``goal`` [rad] (modes that follow the path read it)."""


class AdmittanceMode(InteractionMode):
    """A mode whose reference is the virtual arm driven by the patient's torque (see the module docstring).

    Args:
        arm: the virtual dynamics and walls.
        environment: τ_env(q_v, q̇_v, ref) [N·m], the mode's law.
        name: the mode's name.
    """

    def __init__(self, arm: VirtualArm, environment: Callable[[FloatArray, FloatArray, Reference], FloatArray],
                 name: str) -> None:
        self.arm = arm
        self.environment = environment
        self.name = name
        n = len(arm.inertia)
        self.q = np.zeros(n)
        self.dq = np.zeros(n)
        self._ddq = np.zeros(n)
        self.torque = np.full(n, np.nan)  # τ_env + τ_wall of the last step [N·m]

    def reset(self, q: FloatArray, ref: Reference) -> None:
        self.q = np.array(q, dtype=float)
        self.dq = np.zeros_like(self.q)
        self._ddq = np.zeros_like(self.q)

    def acceleration(self, q: FloatArray, dq: FloatArray, ref: Reference, tau_int: FloatArray) -> FloatArray:
        """q̈_v [rad/s²] at (q_v, q̇_v) under the patient's torque."""
        return self.arm.sample(q, dq, self._ddq, tau_int + self.environment(q, dq, ref), 0.0)[2]

    def shape(self, ref: Reference, tau_int: FloatArray, dt: float) -> Reference:
        if dt <= 0.0:
            return Reference(self.q.copy(), self.dq.copy(), self._ddq.copy(), np.zeros_like(self.q))
        env = self.environment(self.q, self.dq, ref)
        out = self.arm.sample(self.q, self.dq, self._ddq, tau_int + env, dt)
        self.q, self.dq, self._ddq = out[0], out[1], out[2]
        np.add(env, out[4], out=self.torque)  # the mode's own torque on the virtual arm: environment and walls
        return Reference(out[0], out[1], out[2], out[3])  # rows of a fresh array, never changed in place


def transparent(arm: VirtualArm) -> AdmittanceMode:
    """The patient moves freely: no environment torque."""
    return AdmittanceMode(arm, lambda q, dq, ref: np.zeros_like(q), "transparent")


def weight_support(arm: VirtualArm, gravity: Gravity, fraction: float) -> AdmittanceMode:
    """The robot carries ``fraction`` (0–1) of the arm's weight ``gravity(q)`` [N·m]; the patient the rest."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"weight_support fraction must be in [0, 1], got {fraction}")
    return AdmittanceMode(arm, lambda q, dq, ref: -(1.0 - fraction) * gravity(q), "weight_support")


def resistive(arm: VirtualArm, stiffness: FloatArray, damping: FloatArray, rest: FloatArray) -> AdmittanceMode:
    """An elastic [N·m/rad] and viscous [N·m·s/rad] resistance against motion away from ``rest`` [rad]."""
    return AdmittanceMode(arm, lambda q, dq, ref: -stiffness * (q - rest) - damping * dq, "resistive")


def dead_zone(x: FloatArray, width: FloatArray) -> FloatArray:
    """x outside ±width, shifted to start at 0 there; 0 inside."""
    return np.sign(x) * np.maximum(np.abs(x) - width, 0.0)


class AssistAsNeeded(AdmittanceMode):
    """``active_assisted``: a spring to the path outside a tunnel, its gain adapted per repetition.

    The error is measured against the spatial path of the session's step, the straight joint-space segment
    from its start to its goal, inside a moving window (Duschau-Wicke's path control): the path point is
    the nearest one to q_v that is not behind the time-indexed reference q_d. A patient ahead of q_d along
    the path is not in need (error only across the path, or past the goal); one behind it is measured
    against q_d. The path damping acts on the velocity across the path when ahead, on q̇_v − q̇_d when behind.

    Args:
        arm: the virtual dynamics and walls.
        tunnel: half-width of the tunnel around the path [rad], per joint.
        gain: the initial assistance stiffness k [N·m/rad], per joint.
        path_damping: B_a [N·m·s/rad] on the velocity error to the path.
        forgetting: f in (0, 1]: the share of the gain kept from one repetition to the next.
        learning: g [N·m/rad per rad]: the gain added per rad of mean excess error.
        gain_max: the gain's upper bound [N·m/rad].
    """

    def __init__(self, arm: VirtualArm, *, tunnel: FloatArray, gain: FloatArray, path_damping: FloatArray,
                 forgetting: float, learning: float, gain_max: FloatArray) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"active_assisted forgetting must be in (0, 1], got {forgetting}")
        super().__init__(arm, self._assistance, "active_assisted")
        self.tunnel = np.asarray(tunnel, dtype=float)
        self.gain = np.array(gain, dtype=float)
        self.path_damping = np.asarray(path_damping, dtype=float)
        self.forgetting = float(forgetting)
        self.learning = float(learning)
        self.gain_max = np.asarray(gain_max, dtype=float)
        self.gains: list[FloatArray] = [self.gain.copy()]  # the gain at the start of each repetition
        self._excess = np.zeros_like(self.gain)
        self._cycles = 0
        self._start = np.zeros_like(self.gain)  # the path's start [rad]
        self._direction = np.zeros_like(self.gain)  # its unit direction, 0 for a hold
        self._length = 0.0  # its length [rad]

    def begin_segment(self, start: FloatArray, goal: FloatArray) -> None:
        self._start = np.array(start, dtype=float)
        chord = np.asarray(goal, dtype=float) - self._start
        self._length = float(np.linalg.norm(chord))
        self._direction = chord / self._length if self._length > 0.0 else np.zeros_like(chord)

    def path_error(self, q: FloatArray, dq: FloatArray, ref: Reference) -> tuple[FloatArray, FloatArray]:
        """(q_v − the path point, q̇_v − the path velocity) in the moving window (see the class docstring)."""
        u = self._direction
        ahead = float(u @ (q - self._start))
        if self._length == 0.0 or ahead <= float(u @ (ref.q - self._start)):
            return q - ref.q, dq - ref.dq
        point = self._start + min(ahead, self._length) * u
        return q - point, dq - float(u @ dq) * u

    def _assistance(self, q: FloatArray, dq: FloatArray, ref: Reference) -> FloatArray:
        error, rate = self.path_error(q, dq, ref)
        excess = dead_zone(error, self.tunnel)
        self._excess += np.abs(excess)
        self._cycles += 1
        return -self.gain * excess - self.path_damping * rate

    def end_repetition(self, index: int) -> None:
        mean_excess = self._excess / max(self._cycles, 1)
        self.gain = np.minimum(self.forgetting * self.gain + self.learning * mean_excess, self.gain_max)
        self.gains.append(self.gain.copy())
        self._excess = np.zeros_like(self.gain)
        self._cycles = 0
