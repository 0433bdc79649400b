"""Measured joint acceleration for the dynamic sliding-mode laws: a model-assisted observer.

The dynamic laws need q̈ in σ; taken from the nominal model alone it would remove all robustness to model
error, and a plain low-pass filtered velocity difference puts the filter's lag inside the σ → u̇ → q̈ loop.
So the estimate is split (a complementary filter, i.e. a disturbance observer)::

    â_k = m_k + r̂_k,    r̂_k = r̂_{k−1} + β (Δq̇/Δt − ½(m⁺_{k−1} + m_k) − r̂_{k−1}),    β = 1 − exp(−2π f_c Δt)

m_k is the nominal model's q̈ at the current state and torque (``model_now``), m⁺ its q̈ at the start of
the last period with the torque then applied (``expect``), r̂ the measured residual, low-pass filtered at
f_c (``accel_cutoff_hz``, default 40 Hz). Without a model (m ≡ 0) this is the plain filtered difference.
The reasoning behind the split and the bandwidth is in ``docs/controllers.md``.

Units: rad/s, rad/s², s, Hz. Real-time safe: one compiled call per update (``kernels.observe``), which
allocates only the returned â.
"""

from __future__ import annotations

import math

import numpy as np

from exort.controllers.kernels import EXPECTED, LAST_DQ, OBSERVER_ROWS, RESIDUAL, VALUE, observe
from hal.types import FloatArray


class AccelerationEstimator:
    """Model-assisted filtered difference of measured joint velocity [rad/s²] (see the module docstring).

    Args:
        n: number of joints.
        cutoff_hz: the residual filter's corner frequency f_c [Hz] (> 0).

    Attributes:
        obs: the observer's state, (``kernels.OBSERVER_ROWS``, n): the last velocity, r̂, m⁺ and â, updated in
            place by ``update`` (and by the dynamic law's compiled step, ``kernels.dynamic_law``).
    """

    def __init__(self, n: int, cutoff_hz: float = 40.0) -> None:
        if not cutoff_hz > 0:
            raise ValueError(f"cutoff_hz must be > 0, got {cutoff_hz}")
        self.cutoff_hz = float(cutoff_hz)
        self.n = n
        self.obs = np.zeros((OBSERVER_ROWS, n))
        self._zeros = np.zeros(n)  # m ≡ 0: the model-free filtered difference (read only)
        self._dt = -1.0
        self._beta = 0.0

    @property
    def value(self) -> FloatArray:
        """The last estimate â [rad/s²] (a copy)."""
        return self.obs[VALUE].copy()

    @property
    def residual(self) -> FloatArray:
        """The filtered residual r̂ [rad/s²]: measured minus the model's acceleration (a copy)."""
        return self.obs[RESIDUAL].copy()

    def reset(self, dq: FloatArray, ddq0: FloatArray | None = None) -> None:
        """Start from measured velocity ``dq`` with the model's q̈ ``ddq0`` (default zero), residual zero."""
        obs = self.obs
        obs[LAST_DQ] = dq
        obs[VALUE] = 0.0 if ddq0 is None else ddq0
        obs[EXPECTED] = obs[VALUE]
        obs[RESIDUAL] = 0.0

    def beta(self, dt: float) -> float:
        """The residual filter's gain β = 1 − exp(−2π f_c dt) for a step of ``dt`` [s] (0 for dt ≤ 0).
        Recomputed only when dt changes; real-time safe."""
        if not dt > 0.0:
            return 0.0
        if dt != self._dt:
            self._dt = dt
            self._beta = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
        return self._beta

    def update(self, dq: FloatArray, dt: float, model_now: FloatArray | None = None) -> FloatArray:
        """Feed the velocity measured ``dt`` [s] after the previous one and the model's q̈ now
        (before the new command); returns â (a new array). A non-positive dt leaves â unchanged."""
        m = self._zeros if model_now is None else model_now
        out = np.empty(self.n)
        observe(dq, dt, m, self.obs, self.beta(dt), out)
        return out

    def expect(self, model_start: FloatArray) -> None:
        """The model's q̈ at the start of the coming period, with the torque just commanded."""
        self.obs[EXPECTED] = model_start
