"""The sensorless interaction-torque estimate: De Luca's generalized-momentum observer (the residual).

Model: M(q)q̈ + n(q,q̇) + f(q̇) = τ + τ_int, n = Cq̇ + g. With p = M q̇ and Ṁ = C + Cᵀ, ṗ = τ − f + Cᵀq̇ − g + τ_int,
so r = K_O(p − p(0) − ∫(τ − f + Cᵀq̇ − g + r)) obeys ṙ = K_O(τ_int − r): a first-order low-pass of the true
interaction torque with corner K_O = 2π·``bandwidth_hz``, needing no q̈. Since ṗ − Cᵀq̇ + g = Mq̈ + n, the
integral over one control period h is ∫(Mq̈ + n) dt, taken here by the midpoint rule in one RNEA call:
RNEA(q̄, q̄̇, Δq̇/h) = M(q̄)Δq̇/h + n(q̄, q̄̇) with q̄, q̄̇ the mean of the period's two samples; the friction, whose
smoothed Coulomb term is stiff, is averaged over the two samples. Exact discretisation of the filter with the
torque held: r ← a r + (1 − a)(RNEA(q̄, q̄̇, Δq̇/h) + f̄ − τ), a = e^(−K_O h). The quadrature is second order in h,
as a trapezoid over Δp/h and Cᵀq̇ − g is (one CRBA, a Coriolis matrix and a gravity pass: 1.7 × the cost); on
tests/test_momentum_observer.py's runs the two differ by ≤ 0.2 % of the peak residual.

Model error: with a nominal M̂, n̂, f̂ the residual converges to τ_int + (M̂−M)q̈ + (n̂−n) + (f̂−f): every model
error reads as an interaction torque (a payload or mass error at rest as ĝ − g). Lower the bandwidth to damp
noise, not model error.

Units: rad, rad/s, N·m, s, Hz. Real-time: ``update`` is one RNEA and two compiled calls on preallocated state (the
rows of one work array: one argument to unbox per call, not one per row); ``reset`` is start-up work. ``update``
returns the observer's own ``residual`` array, rewritten by the next one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numba import float64, njit, void

from exort.model import RobotModel
from hal.types import FloatArray

_V = float64[:]
_M = float64[:, :]


#: the rows of the observer's work array: the friction constants, the last sample, the period's mean friction, the
#: RNEA input of the period (mean q, mean q̇, Δq̇/h) and the residual
VISCOUS, COULOMB, INV_VC, Q_PREV, DQ_PREV, F_PREV, F_MEAN, Q_MID, DQ_MID, ACC, RESIDUAL = range(11)


@njit(void(_V, _V, float64, _M), cache=True, nogil=True, error_model="numpy")
def _midpoint(q: FloatArray, dq: FloatArray, inv_dt: float, work: FloatArray) -> None:
    """In place: the period's mean state (work[Q_MID], work[DQ_MID]), Δq̇/h (work[ACC]) and mean friction
    (work[F_MEAN]); then the last sample (work[Q_PREV], work[DQ_PREV], work[F_PREV]) ← this one. With inv_dt = 0
    only the last sample."""
    for i in range(q.shape[0]):
        f_i = work[VISCOUS, i] * dq[i] + work[COULOMB, i] * np.tanh(dq[i] * work[INV_VC, i])
        if inv_dt > 0.0:
            work[Q_MID, i] = 0.5 * (q[i] + work[Q_PREV, i])
            work[DQ_MID, i] = 0.5 * (dq[i] + work[DQ_PREV, i])
            work[ACC, i] = (dq[i] - work[DQ_PREV, i]) * inv_dt
            work[F_MEAN, i] = 0.5 * (f_i + work[F_PREV, i])
        work[Q_PREV, i] = q[i]
        work[DQ_PREV, i] = dq[i]
        work[F_PREV, i] = f_i


@njit(void(_V, _V, float64, _M), cache=True, nogil=True, error_model="numpy")
def _filter(inverse_dynamics: FloatArray, tau: FloatArray, a: float, work: FloatArray) -> None:
    """In place: work[RESIDUAL] ← a·work[RESIDUAL] + (1 − a)(RNEA + f̄ − τ)."""
    for i in range(tau.shape[0]):
        work[RESIDUAL, i] = a * work[RESIDUAL, i] + (1.0 - a) * (inverse_dynamics[i] + work[F_MEAN, i] - tau[i])


class MomentumObserver:
    """The residual r ≈ τ_int [N·m] of one robot model (see the module docstring).

    Args:
        robot: the nominal model the residual is computed on.
        bandwidth_hz: the observer's corner frequency [Hz], > 0.
        friction: include the robot config's friction model in f̂ (False: f̂ = 0), for all joints or per
            joint (False where the torque fed to ``update`` is a link-side joint torque sensor's, which the
            joint's friction is already behind).
    """

    def __init__(self, robot: RobotModel, bandwidth_hz: float, *, friction: bool | Sequence[bool] = True) -> None:
        if not (bandwidth_hz > 0.0 and math.isfinite(bandwidth_hz)):
            raise ValueError(f"observer bandwidth_hz must be a finite number > 0, got {bandwidth_hz}")
        self.model = robot.model
        self.data = robot.model.createData()
        self.gain = 2.0 * math.pi * float(bandwidth_hz)  # K_O [1/s]
        n = robot.n
        on = np.broadcast_to(np.asarray(friction, dtype=float), (n,))
        self._work = np.zeros((11, n))
        self._work[VISCOUS] = robot.viscous_friction * on
        self._work[COULOMB] = robot.coulomb_friction * on
        self._work[INV_VC] = 1.0 / robot.coulomb_velocity
        self.residual = self._work[RESIDUAL]  # a view: the work array's row
        self._rnea_input = (self._work[Q_MID], self._work[DQ_MID], self._work[ACC])  # the period's, views
        self._dt = 0.0  # the period the filter's pole ``_a`` is for [s]
        self._a = 1.0

    def reset(self, q: FloatArray, dq: FloatArray) -> None:
        """Start at this sample with r = 0."""
        self.residual.fill(0.0)
        _midpoint(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), 0.0, self._work)

    def update(self, q: FloatArray, dq: FloatArray, tau_applied: FloatArray, dt: float) -> FloatArray:
        """Take the next sample (float64 arrays), ``dt`` [s] after the last, under the torque applied in between [N·m];
        returns ``residual`` (the observer's own array, rewritten by the next update: copy it to keep it).
        A sample with no time passed (dt ≤ 0) changes nothing."""
        if dt <= 0.0:
            return self.residual
        if dt != self._dt:
            self._dt, self._a = dt, math.exp(-self.gain * dt)
        work = self._work
        _midpoint(q, dq, 1.0 / dt, work)
        _filter(pin.rnea(self.model, self.data, *self._rnea_input), tau_applied, self._a, work)
        return self.residual
