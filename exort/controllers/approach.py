"""The shaped approach of the dynamic sliding-mode law: a time-optimal, jerk-limited offset onto the reference.

Started off its reference, the bounded dynamic law's σ₀ ≈ α₁α₂e₀ grows as the bandwidth squared while σ may
fall at most at ρ_j = κR_j/M_jj: the error crawls at ρ_j/(α₁α₂). ``approach: shaped`` makes the law track
q_r = q_d + δ instead, δ per joint the time-optimal move (Ruckig, ``Synchronization.No``) from (e₀, ė₀, 0)
to rest at 0 with |δ̈_j| ≤ a_j = s_τ·τ_peak_j/M_jj(q₀) and |δ⃛_j| ≤ j_j = s_R·R_j/M_jj(q₀) (s_τ, s_R: the
torque and rate shares). The approach's own torque Σ_k M_jk δ̈_k is then within s_τ(τ_peak_j +
Σ_{k≠j} |M_jk| τ_peak_k/M_kk), near s_τ·τ_peak_j on this arm's nearly diagonal M, and its torque rate within
the same with s_R and R: 1 − s of each drive stays for gravity, the coupling and q_d's own motion. e_r = q − q_r
starts at 0 (σ₀ ≈ 0), and from its duration on δ ≡ 0: the law is then the unshaped one, bit for bit.
Derivation: ``docs/controllers.md``. ``offset_move`` also gives ``bench/transient_bound.py`` its bound.

Units: rad, rad/s, rad/s², rad/s³, s. Real-time rules: ``ShapedApproach.start`` plans (one Ruckig calculation,
allocating; at reset); ``shift`` is one compiled call into preallocated rows per cycle and allocates nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import float64, njit, types
from numpy.typing import NDArray
from ruckig import InputParameter, Ruckig, RuckigError, Synchronization, Trajectory

from exort.trajectory.reference import Reference
from exort.trajectory.smoothing import ruckig_error
from hal.types import FloatArray

#: Ruckig's velocity limit for a move without one [rad/s]
NO_VELOCITY_LIMIT = 1e6
#: phases of one joint's jerk-limited profile (Ruckig's seven; no brake phase: the move starts at δ̈ = 0 and
#: no velocity limit binds, so Ruckig never prepends one)
PHASES = 7
#: columns of a move's table: the phase's start time [s], δ, δ̇, δ̈ there and its constant jerk δ⃛
T0, P, V, A, J = range(5)
COLUMNS = 5

BoolArray = NDArray[np.bool_]
_V = float64[:]
_M = float64[:, :]
_T = float64[:, :, :]


@njit(types.void(_T, _V, float64, _M), cache=True, nogil=True, error_model="numpy")
def offset_at(table: FloatArray, duration: FloatArray, t: float, out: FloatArray) -> None:
    """δ, δ̇, δ̈, δ⃛ at t [s] into rows 0-3 of ``out`` (4, n): the cubic of the phase t is in; exactly 0 from
    the joint's duration on."""
    for j in range(duration.shape[0]):
        if not t < duration[j]:
            for r in range(4):
                out[r, j] = 0.0
            continue
        k = PHASES - 1
        while k > 0 and table[j, k, T0] > t:
            k -= 1
        row = table[j, k]
        x = t - row[T0]
        jerk = row[J]
        out[0, j] = row[P] + x * (row[V] + x * (0.5 * row[A] + x * jerk / 6.0))
        out[1, j] = row[V] + x * (row[A] + 0.5 * x * jerk)
        out[2, j] = row[A] + x * jerk
        out[3, j] = jerk


@njit(types.boolean(_T, _V, float64, _V, _V, _V, _V, _M), cache=True, nogil=True, error_model="numpy")
def shifted_reference(table: FloatArray, duration: FloatArray, t: float, q_d: FloatArray, dq_d: FloatArray,
                      ddq_d: FloatArray, dddq_d: FloatArray, out: FloatArray) -> bool:
    """q_r = q_d + δ and its three derivatives at t [s] into rows 0-3 of ``out`` (4, n); True while some joint's
    move is still running at t."""
    offset_at(table, duration, t, out)
    running = False
    for j in range(q_d.shape[0]):
        out[0, j] += q_d[j]
        out[1, j] += dq_d[j]
        out[2, j] += ddq_d[j]
        out[3, j] += dddq_d[j]
        running = running or t < duration[j]
    return running


@dataclass(frozen=True)
class OffsetMove:
    """Per joint, the time-optimal move of an offset δ to rest at 0: ``table`` (n, PHASES, COLUMNS), the phases
    (columns ``T0``, ``P``, ``V``, ``A``, ``J``), and ``duration`` (n,) [s]."""

    table: FloatArray
    duration: FloatArray

    def sample(self, times: FloatArray) -> FloatArray:
        """δ, δ̇, δ̈, δ⃛ at each of ``times`` [s]: a new (len(times), 4, n) array."""
        out = np.empty((len(times), 4, self.duration.shape[0]))
        for i, t in enumerate(times):
            offset_at(self.table, self.duration, float(t), out[i])
        return out


def coupled_limits(mass: FloatArray, bound: FloatArray, moving: BoolArray | None = None) -> FloatArray:
    """Per joint k the largest |x_k| = θ_k·b_k/M_kk [rad/s² or rad/s³] for which |Σ_k M_jk x_k| ≤ b_j on every
    joint j, whatever the signs of the x_k, when only the ``moving`` joints (default: all) have x_k ≠ 0: with
    c_j = Σ_{l moving} |M_jl| b_l/M_ll, θ_k = min(1, b_j/c_j over the joints j coupled to k (M_jk ≠ 0)), so
    Σ_{k moving} |M_jk| θ_k b_k/M_kk ≤ (b_j/c_j)·c_j = b_j. ``mass`` (n, n) symmetric [kg·m²], ``bound`` (n,)
    [N·m or N·m/s]."""
    mass = np.asarray(mass, dtype=float)
    own = np.diag(mass)
    weight = bound / own if moving is None else np.where(moving, bound / own, 0.0)
    share = np.abs(mass) @ weight  # c_j
    room = np.divide(bound, share, out=np.full(own.shape, np.inf), where=share > 0.0)  # b_j / c_j
    theta = np.minimum(np.min(np.where(mass != 0.0, room[:, None], np.inf), axis=0), 1.0)
    return np.asarray(theta * bound / own, dtype=float)


def _joint_move(e0: float, de0: float, acceleration: float, jerk: float, row: FloatArray) -> float:
    """One joint's time-optimal move of δ from (e₀, ė₀, 0) to rest at 0: its phases into ``row`` (PHASES,
    COLUMNS), its duration returned [s]. Raises ValueError with Ruckig's reason."""
    inp = InputParameter(1)
    inp.synchronization = Synchronization.No
    inp.current_position, inp.current_velocity = [e0], [de0]
    inp.current_acceleration = inp.target_position = inp.target_velocity = inp.target_acceleration = [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [NO_VELOCITY_LIMIT], [acceleration], [jerk]
    traj = Trajectory(1)
    try:
        Ruckig(1).calculate(inp, traj)
    except (RuckigError, ValueError) as exc:  # ValueError: a result code the binding cannot name
        raise ValueError(ruckig_error(exc)) from None
    prof = traj.profiles[0][0]
    row[:, T0] = np.concatenate([[0.0], np.cumsum(prof.t[:-1])])
    row[:, P], row[:, V], row[:, A], row[:, J] = prof.p[:PHASES], prof.v[:PHASES], prof.a[:PHASES], prof.j
    return float(np.sum(prof.t))


def offset_move(e0: FloatArray, de0: FloatArray, acceleration: FloatArray, jerk: FloatArray,
                refused: list[str] | None = None) -> OffsetMove:
    """The per-joint time-optimal move from δ = e₀, δ̇ = ė₀, δ̈ = 0 to rest at 0 with |δ̈| ≤ ``acceleration``
    and |δ⃛| ≤ ``jerk`` (per joint, > 0), no velocity limit, each joint on its own (one Ruckig calculation
    each). A joint Ruckig refuses (a state that is not finite, a move over its longest, or an offset at its
    precision: |e₀| ~ 10⁻⁸ rad with a steep jerk) stays at rest, and its reason is appended to ``refused``.

    Raises:
        ValueError: a joint was refused and ``refused`` is None.
    """
    e0, de0 = np.asarray(e0, dtype=float), np.asarray(de0, dtype=float)
    acceleration, jerk = np.asarray(acceleration, dtype=float), np.asarray(jerk, dtype=float)
    n = e0.shape[0]
    table, duration = np.zeros((n, PHASES, COLUMNS)), np.zeros(n)
    for j in range(n):
        try:
            duration[j] = _joint_move(float(e0[j]), float(de0[j]), float(acceleration[j]), float(jerk[j]), table[j])
        except ValueError as exc:
            reason = f"joint {j}: no approach move from e0 {e0[j]!r}, de0 {de0[j]!r}: {exc}"
            if refused is None:
                raise ValueError(reason) from None
            table[j], duration[j] = 0.0, 0.0
            refused.append(reason)
    return OffsetMove(table, duration)


class ShapedApproach:
    """The offset δ a dynamic law adds to its reference after a start (module docstring).

    Args:
        torque_peak, rate_limit: the drives' peak torque [N·m] and torque-rate limit [N·m/s], (n,).
        torque_share, rate_share: the shares s_τ, s_R of them the move may spend on each joint's own inertia.
    """

    def __init__(self, torque_peak: FloatArray, rate_limit: FloatArray, torque_share: float, rate_share: float):
        self._torque = torque_share * np.asarray(torque_peak, dtype=float)
        self._rate = rate_share * np.asarray(rate_limit, dtype=float)
        n = self._torque.shape[0]
        self.move = OffsetMove(np.zeros((n, PHASES, COLUMNS)), np.zeros(n))
        self.t = 0.0  # time since the start [s], advanced by each update's dt
        self.running = False
        self.error = ""  # why the last start left joints unshaped that it meant to shape (Ruckig refused them)
        self._rows = np.zeros((4, n))
        self._shaped = Reference(*self._rows)

    def start(self, e0: FloatArray, de0: FloatArray, mass: FloatArray) -> None:
        """Plan the move of δ from (e₀, ė₀) [rad, rad/s] within the torque and rate shares on the mass matrix
        M(q₀) [kg·m²] (``coupled_limits`` of the moving joints); a joint with e₀ = ė₀ = 0 does not move. A joint
        Ruckig refuses (``offset_move``) is not shaped, and ``error`` says why: that joint tracks q_d (the
        supervisor judges a non-finite state). Not real-time (one Ruckig calculation per joint)."""
        moving = (e0 != 0.0) | (de0 != 0.0)
        refused: list[str] = []
        self.move = offset_move(e0, de0, coupled_limits(mass, self._torque, moving),
                                coupled_limits(mass, self._rate, moving), refused)
        self.error = "; ".join(refused)
        self.t = 0.0
        self.running = bool(np.any(self.move.duration > 0.0))

    def shift(self, ref: Reference, dt: float) -> Reference:
        """The reference to track now: q_d + δ at the approach's time (then advanced by dt > 0 [s]), or ``ref``
        itself once δ ≡ 0. The shaped one is rewritten by the next call. Real-time safe."""
        if not self.running:
            return ref
        move = self.move
        self.running = shifted_reference(move.table, move.duration, self.t, ref.q, ref.dq, ref.ddq, ref.dddq,
                                         self._rows)
        if dt > 0.0:
            self.t += dt
        return self._shaped if self.running else ref
