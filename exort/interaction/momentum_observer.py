"""The sensorless interaction-torque estimate: De Luca's generalized-momentum observer (the residual).

Model: M(q)q̈ + C(q,q̇)q̇ + g(q) + f(q̇) = τ + τ_int. With p = M q̇ and Ṁ = C + Cᵀ, ṗ = τ − f + Cᵀq̇ − g + τ_int,
so r = K_O(p − p(0) − ∫(τ − f + Cᵀq̇ − g + r)) obeys ṙ = K_O(τ_int − r): a first-order low-pass of the true
interaction torque with corner K_O = 2π·``bandwidth_hz``, needing no q̈. Discretised exactly over each
control period h (the torque held, the model terms averaged over the period's two samples):
r ← a r + (1 − a)(Δp/h − τ + f̄ − (Cᵀq̇)‾ + ḡ), a = e^(−K_O h).

Model error: with a nominal M̂, Ĉ, ĝ, f̂ the residual converges to τ_int + (M̂−M)q̈ + (Ĉ−C)q̇ + (ĝ−g) + (f̂−f):
every model error reads as an interaction torque. A payload or mass error shows up at rest as ĝ − g;
an inertia error only while the arm accelerates. Lower the bandwidth to damp noise, not model error.

Units: rad, rad/s, N·m, s, Hz. Real-time: ``update`` is one CRBA, one Coriolis matrix and one gravity
pass and one compiled call (``_residual_step``) on preallocated state; ``reset`` is start-up work.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import float64, njit, void

from exort.model import RobotModel
from hal.types import FloatArray

_V = float64[:]
_M = float64[:, :]


@njit(void(_M, _M, _V, _V, _V, _V, _V, _V, float64, float64, _V, _V, _V), cache=True, nogil=True,
      error_model="numpy")
def _residual_step(upper_m: FloatArray, coriolis: FloatArray, gravity: FloatArray, dq: FloatArray,
                   tau: FloatArray, viscous: FloatArray, coulomb: FloatArray, inv_vc: FloatArray, inv_dt: float,
                   a: float, p: FloatArray, terms: FloatArray, residual: FloatArray) -> None:
    """One sample, in place: p ← M q̇ (M from its upper triangle), terms ← f − Cᵀq̇ + g, and, when
    ``inv_dt`` > 0, residual ← a·residual + (1 − a)(Δp/h − τ + the two samples' mean terms)."""
    n = dq.shape[0]
    for i in range(n):
        p_i = 0.0
        ct_i = 0.0
        for j in range(n):
            p_i += (upper_m[i, j] if i <= j else upper_m[j, i]) * dq[j]
            ct_i += coriolis[j, i] * dq[j]
        t_i = gravity[i] - ct_i + viscous[i] * dq[i] + coulomb[i] * np.tanh(dq[i] * inv_vc[i])
        if inv_dt > 0.0:
            instantaneous = (p_i - p[i]) * inv_dt - tau[i] + 0.5 * (t_i + terms[i])
            residual[i] = a * residual[i] + (1.0 - a) * instantaneous
        p[i] = p_i
        terms[i] = t_i


class MomentumObserver:
    """The residual r ≈ τ_int [N·m] of one robot model (see the module docstring).

    Args:
        robot: the nominal model the residual is computed on.
        bandwidth_hz: the observer's corner frequency [Hz], > 0.
        friction: include the robot config's friction model in f̂ (False: f̂ = 0).
    """

    def __init__(self, robot: RobotModel, bandwidth_hz: float, *, friction: bool = True) -> None:
        if not (bandwidth_hz > 0.0 and math.isfinite(bandwidth_hz)):
            raise ValueError(f"observer bandwidth_hz must be a finite number > 0, got {bandwidth_hz}")
        self.model = robot.model
        self.data = robot.model.createData()
        self.gain = 2.0 * math.pi * float(bandwidth_hz)  # K_O [1/s]
        on = 1.0 if friction else 0.0
        self._viscous = np.array(robot.viscous_friction * on, dtype=float)
        self._coulomb = np.array(robot.coulomb_friction * on, dtype=float)
        self._inv_vc = np.full(robot.n, 1.0 / robot.coulomb_velocity)
        self.residual = np.zeros(robot.n)
        self._p = np.zeros(robot.n)
        self._terms = np.zeros(robot.n)

    def _sample(self, q: FloatArray, dq: FloatArray, tau: FloatArray, dt: float) -> None:
        model, data = self.model, self.data
        upper_m = pin.crba(model, data, q)
        coriolis = pin.computeCoriolisMatrix(model, data, q, dq)
        gravity = pin.computeGeneralizedGravity(model, data, q)
        inv_dt = 1.0 / dt if dt > 0.0 else 0.0
        _residual_step(upper_m, coriolis, gravity, np.asarray(dq, dtype=float), np.asarray(tau, dtype=float),
                       self._viscous, self._coulomb, self._inv_vc, inv_dt, math.exp(-self.gain * dt), self._p,
                       self._terms, self.residual)

    def reset(self, q: FloatArray, dq: FloatArray) -> None:
        """Start at this sample with r = 0."""
        self.residual = np.zeros(len(dq))
        self._sample(q, dq, self.residual, 0.0)

    def update(self, q: FloatArray, dq: FloatArray, tau_applied: FloatArray, dt: float) -> FloatArray:
        """Take the next sample, ``dt`` [s] after the last, under the torque applied in between [N·m];
        returns the residual (a fresh array). A sample with no time passed (dt ≤ 0) changes nothing."""
        if dt <= 0.0:
            return self.residual.copy()
        self._sample(q, dq, tau_applied, dt)
        return self.residual.copy()
