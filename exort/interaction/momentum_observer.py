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
pass, with small numpy temporaries; ``reset`` is start-up work.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from exort.model import RobotModel
from hal.types import FloatArray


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
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.gain = 2.0 * math.pi * float(bandwidth_hz)  # K_O [1/s]
        self.friction = friction
        self.residual = np.zeros(robot.n)
        self._p = np.zeros(robot.n)
        self._terms = np.zeros(robot.n)

    def _momentum_and_terms(self, q: FloatArray, dq: FloatArray) -> tuple[FloatArray, FloatArray]:
        """p = M(q)q̇ and the model terms f(q̇) − C(q,q̇)ᵀq̇ + g(q) at one sample."""
        model, data = self.model, self.data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        coriolis = pin.computeCoriolisMatrix(model, data, q, dq)
        terms = pin.computeGeneralizedGravity(model, data, q) - coriolis.T @ dq
        if self.friction:
            terms = terms + self.robot.friction(dq)
        return M @ dq, terms

    def reset(self, q: FloatArray, dq: FloatArray) -> None:
        """Start at this sample with r = 0."""
        self.residual = np.zeros(self.robot.n)
        self._p, self._terms = self._momentum_and_terms(q, dq)

    def update(self, q: FloatArray, dq: FloatArray, tau_applied: FloatArray, dt: float) -> FloatArray:
        """Take the next sample, ``dt`` [s] after the last, under the torque applied in between [N·m];
        returns the residual (a fresh array). A sample with no time passed (dt ≤ 0) changes nothing."""
        if dt <= 0.0:
            return self.residual
        p, terms = self._momentum_and_terms(q, dq)
        instantaneous = (p - self._p) / dt - tau_applied + 0.5 * (terms + self._terms)
        a = math.exp(-self.gain * dt)
        self.residual = a * self.residual + (1.0 - a) * instantaneous
        self._p, self._terms = p, terms
        return self.residual
