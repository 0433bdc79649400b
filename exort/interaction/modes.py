"""Interaction modes: the reference the inner tracking law follows, shaped by the patient's torque.

Every interactive mode is an admittance around the inner tracking law, as ros2_control's
admittance_controller wraps an inner position loop. A virtual arm (q_v, q̇_v) obeys

    M_v q̈_v + D_v q̇_v = τ_int + τ_env(q_v, q̇_v, ref) + τ_wall(q_v, q̇_v)

and the inner law (the ADTSMC by default) tracks it. The safety layer limits the inner law's torque
as in any session. τ_int is the patient's torque (sensor or ``momentum_observer``; NaN reads as 0).
τ_env is the mode's environment:

- ``transparent``: 0, so the patient moves the arm freely;
- ``weight_support``: −(1 − f)·g(q_v), so the patient carries the share 1 − f of the arm's weight;
- ``resistive``: −K(q_v − q_0) − B q̇_v, an elastic and viscous resistance;
- ``active_assisted``: −k·dz(q_v − p, tunnel) − B_a(q̇_v − ṗ), help only outside a tunnel around the
  path point p (``AssistAsNeeded``), with the gain adapted across repetitions (Emken & Reinkensmeyer):
  k ← forgetting·k + learning·(mean excess error of the repetition).

``passive`` returns the reference unchanged. τ_wall is a soft wall a ``wall_margin`` inside the
patient's range of motion: a spring and damper that push back before the safety monitor's hard trip.
Integration: semi-implicit Euler at the control period; the environment, the walls and the step are
one compiled call (``_step``) on a parameter matrix built at start-up. Units: rad, rad/s, rad/s², N·m,
kg·m², N·m·s/rad, N·m/rad. Real-time: ``shape`` makes that call (weight_support first evaluates the
nominal gravity) and allocates only its (5, n) result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import float64, int64, njit, void

from exort.trajectory.reference import Reference
from hal.types import FloatArray

#: the interaction modes, by the name a session file gives
MODE_NAMES = ("passive", "active_assisted", "transparent", "weight_support", "resistive")

Gravity = Callable[[FloatArray], FloatArray]

_V = float64[:]
_M = float64[:, :]

#: the environment laws of ``_step``: none (a bias row only), a spring and damper to a rest pose, the path
FREE, SPRING, PATH = range(3)
# rows of the parameter matrix: the virtual arm's, then the law's (SPRING: K, B, q_0; PATH: tunnel, k, B_a,
# the path's start and unit direction, the repetition's summed |excess|)
INERTIA, DAMPING, WALL_LO, WALL_HI, BIAS = range(5)
STIFFNESS, VISCOUS, REST = range(5, 8)
TUNNEL, GAIN, PATH_DAMPING, START, DIRECTION, EXCESS = range(5, 11)


@njit(void(int64, _M, _V, _V, _V, _M, float64, float64, float64, float64, _M), cache=True, nogil=True,
      error_model="numpy")
def _step(law: int, x: FloatArray, tau_int: FloatArray, ref_q: FloatArray, ref_dq: FloatArray, p: FloatArray,
          k_wall: float, d_wall: float, length: float, dt: float, out: FloatArray) -> None:
    """One virtual-arm sample into ``out`` rows [q, q̇, q̈, q⃛, τ_env + τ_wall] at x's rows [q, q̇, q̈_prev];
    with dt > 0 a semi-implicit Euler step of dt, written back into x, the jerk, and (PATH) the excess
    summed into p's EXCESS row. ``length``: the path's [rad] (PATH only)."""
    n = x.shape[1]
    lead, along, speed = False, 0.0, 0.0
    if law == PATH and length > 0.0:
        ahead, behind = 0.0, 0.0
        for i in range(n):
            ahead += p[DIRECTION, i] * (x[0, i] - p[START, i])
            behind += p[DIRECTION, i] * (ref_q[i] - p[START, i])
            speed += p[DIRECTION, i] * x[1, i]
        lead, along = ahead > behind, min(ahead, length)
    for i in range(n):
        q, v = x[0, i], x[1, i]
        env = p[BIAS, i]
        if law == SPRING:
            env -= p[STIFFNESS, i] * (q - p[REST, i]) + p[VISCOUS, i] * v
        elif law == PATH:
            if lead:  # ahead along the path: the error to the path point, the velocity across the path
                e, r = q - (p[START, i] + along * p[DIRECTION, i]), v - speed * p[DIRECTION, i]
            else:
                e, r = q - ref_q[i], v - ref_dq[i]
            excess = max(abs(e) - p[TUNNEL, i], 0.0)
            if dt > 0.0:
                p[EXCESS, i] += excess
            env -= p[GAIN, i] * (excess if e > 0.0 else -excess) + p[PATH_DAMPING, i] * r
        depth = q - min(max(q, p[WALL_LO, i]), p[WALL_HI, i])  # > 0 beyond the upper wall, < 0 beyond the lower
        wall = -k_wall * depth - (d_wall * v if depth != 0.0 else 0.0)
        t = tau_int[i] if tau_int[i] == tau_int[i] else 0.0
        a = (t + env + wall - p[DAMPING, i] * v) / p[INERTIA, i]
        out[2, i] = a
        out[4, i] = env + wall
        if dt > 0.0:
            v += dt * a
            q += dt * v
            out[3, i] = (a - x[2, i]) / dt
            x[0, i], x[1, i], x[2, i] = q, v, a
        else:
            out[3, i] = 0.0
        out[0, i], out[1, i] = q, v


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

    def rows(self) -> list[FloatArray]:
        """The parameter rows INERTIA … WALL_HI of ``_step``."""
        return [np.asarray(self.inertia, dtype=float), np.asarray(self.damping, dtype=float), *self._walls]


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
        name: the mode's name.
        law: FREE, SPRING or PATH, with its parameter rows ``law_rows`` (in row order, from row 5).
        bias: a torque of q_v alone [N·m] (weight_support's ĝ), evaluated each cycle before the step;
        bias_scale: its factor in τ_env, per joint.
    """

    law = FREE

    def __init__(self, arm: VirtualArm, name: str, law_rows: tuple[FloatArray, ...] = (),
                 bias: Gravity | None = None, bias_scale: FloatArray | float = 1.0) -> None:
        self.arm = arm
        self.name = name
        self.bias = bias
        self.bias_scale = np.broadcast_to(np.asarray(bias_scale, dtype=float), (len(arm.inertia),))
        n = len(arm.inertia)
        self.params = np.array([*arm.rows(), np.zeros(n), *(np.broadcast_to(r, (n,)) for r in law_rows)], dtype=float)
        self.state = np.zeros((3, n))  # rows q_v, q̇_v, q̈_v of the last step
        self.torque = np.full(n, np.nan)  # τ_env + τ_wall of the last step [N·m]
        self._walls = (float(arm.wall_stiffness), float(arm.wall_damping))
        self._bias_row = self.params[BIAS]  # a view, written in place

    @property
    def q(self) -> FloatArray:
        return self.state[0]

    @property
    def dq(self) -> FloatArray:
        return self.state[1]

    def reset(self, q: FloatArray, ref: Reference) -> None:
        self.state.fill(0.0)
        self.state[0] = q

    def path_length(self) -> float:
        """The PATH law's path length [rad] (0 for the other laws)."""
        return 0.0

    def sample(self, q: FloatArray, dq: FloatArray, ref: Reference, tau_int: FloatArray) -> FloatArray:
        """(5, n) rows [q, q̇, q̈, 0, τ_env + τ_wall] at (q_v, q̇_v) = (q, dq) under τ_int, without a step."""
        x = np.array([q, dq, np.zeros(len(q))], dtype=float)
        self._evaluate_bias(x[0])
        out = np.empty((5, x.shape[1]))
        _step(self.law, x, np.asarray(tau_int, dtype=float), ref.q, ref.dq, self.params, *self._walls,
              self.path_length(), 0.0, out)
        return out

    def shape(self, ref: Reference, tau_int: FloatArray, dt: float) -> Reference:
        if dt <= 0.0:
            return Reference(self.q.copy(), self.dq.copy(), self.state[2].copy(), np.zeros_like(self.q))
        self._evaluate_bias(self.state[0])
        out = np.empty((5, self.state.shape[1]))
        _step(self.law, self.state, tau_int, ref.q, ref.dq, self.params, *self._walls, self.path_length(), dt, out)
        self.torque = out[4]  # the mode's own torque on the virtual arm; ``out`` is never changed in place
        self._stepped()
        return Reference(out[0], out[1], out[2], out[3])

    def _evaluate_bias(self, q: FloatArray) -> None:
        if self.bias is not None:
            np.multiply(self.bias(q), self.bias_scale, out=self._bias_row)

    def _stepped(self) -> None:
        """After each step (PATH counts its cycles)."""


def transparent(arm: VirtualArm) -> AdmittanceMode:
    """The patient moves freely: no environment torque."""
    return AdmittanceMode(arm, "transparent")


def weight_support(arm: VirtualArm, gravity: Gravity, fraction: FloatArray | float) -> AdmittanceMode:
    """The robot carries ``fraction`` (0–1, one or per joint) of the arm's weight ``gravity(q)`` [N·m]; the
    patient the rest."""
    f = np.asarray(fraction, dtype=float)
    if not np.all((f >= 0.0) & (f <= 1.0)):
        raise ValueError(f"weight_support fraction must be in [0, 1], got {fraction}")
    return AdmittanceMode(arm, "weight_support", bias=gravity, bias_scale=-(1.0 - f))


class _Resistive(AdmittanceMode):
    law = SPRING


def resistive(arm: VirtualArm, stiffness: FloatArray, damping: FloatArray, rest: FloatArray) -> AdmittanceMode:
    """An elastic [N·m/rad] and viscous [N·m·s/rad] resistance against motion away from ``rest`` [rad]."""
    return _Resistive(arm, "resistive", (stiffness, damping, rest))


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

    law = PATH

    def __init__(self, arm: VirtualArm, *, tunnel: FloatArray, gain: FloatArray, path_damping: FloatArray,
                 forgetting: float, learning: float, gain_max: FloatArray) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"active_assisted forgetting must be in (0, 1], got {forgetting}")
        n = len(arm.inertia)
        super().__init__(arm, "active_assisted", (tunnel, gain, path_damping, np.zeros(n), np.zeros(n), np.zeros(n)))
        self.forgetting = float(forgetting)
        self.learning = float(learning)
        self.gain_max = np.asarray(gain_max, dtype=float)
        self.gains: list[FloatArray] = [self.gain.copy()]  # the gain at the start of each repetition
        self._cycles = 0
        self._length = 0.0  # the path's length [rad]

    @property
    def gain(self) -> FloatArray:
        """k [N·m/rad], per joint."""
        return self.params[GAIN]

    def path_length(self) -> float:
        return self._length

    def begin_segment(self, start: FloatArray, goal: FloatArray) -> None:
        chord = np.asarray(goal, dtype=float) - start
        self._length = float(np.linalg.norm(chord))
        self.params[START] = start
        self.params[DIRECTION] = chord / self._length if self._length > 0.0 else 0.0

    def _stepped(self) -> None:
        self._cycles += 1

    def end_repetition(self, index: int) -> None:
        mean_excess = self.params[EXCESS] / max(self._cycles, 1)
        self.params[GAIN] = np.minimum(self.forgetting * self.gain + self.learning * mean_excess, self.gain_max)
        self.gains.append(self.gain.copy())
        self.params[EXCESS] = 0.0
        self._cycles = 0
