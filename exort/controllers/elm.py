"""The Extreme Learning Machine of ``adtsmc_exp``: adaptive reaching gains K̂₁, K̂₂ (paper §2.3-2.4) and a
learned lumped disturbance Δ̂.

One hidden layer of ``neurons`` ReLU units with fixed random input weights (drawn once from ``seed``) over
the normalised (q, q̇, e, ė, σ); per joint K̂ = clip(ŴᵀH + B̂, K_min, K_max). The output layer grows with
|σ| (K̂₁) and |σ|^1.5 (K̂₂) at rate η/2 (the sign of the printed eq. 34-37 corrected, paper-notes
decision 4), with an optional exact leakage λ back to the initial weights; no growth inside the dead
zone, at the upper bound (projection) or on a joint the caller reports saturated (``frozen``).
Ŵ(0) = 0 and B̂(0) = (K₁, K₂) of the YAML, so the adaptive controller starts as the constant-gain one.
With ``disturbance_rate`` Γ > 0 a third output Δ̂ = Ŵ_dᵀφ + B̂_dφ₀ learns the jerk the nominal model misses
(σ̇ = −reach(σ) + Δ − Δ̂), on features of (q, q̇) alone scaled to |(φ, φ₀)| = 1: Ŵ̇_d = Γφσ, Ḃ_d = Γφ₀σ, the
gradient law of V = ½σ² + ½|W̃_d|²/Γ, with leakage λ_d to 0 and no growth on a frozen joint, one whose
reaching term or Δ̂ is on its bound (``clamped``), or while the caller holds it (``learn``: the dynamic
law's shaped approach, a one-off transient).
The equations and the reasoning are in ``docs/controllers.md``.

Units: K̂₁, K̂₂ as the reaching gains (rad/s³ in the dynamic law), σ in rad/s², Δ̂ in rad/s³, Γ in 1/s²,
λ and λ_d in 1/s. Deterministic: the same seed gives the same W_in, b_in and therefore the same run.
Real-time safe: one compiled call per step (``kernels.elm_step``); it allocates only the returned outputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exort.controllers.kernels import ElmArgs, elm_step
from hal.config_section import Section
from hal.types import FloatArray


@dataclass(frozen=True)
class ElmConfig:
    """ELM parameters (see the module docstring). Gains per joint, shape (n,)."""

    neurons: int
    seed: int
    eta: float
    dead_zone: float
    leakage: float
    sigma_cap: float
    k1_min: FloatArray
    k1_max: FloatArray
    k2_min: FloatArray
    k2_max: FloatArray
    q_scale: float
    dq_scale: float
    e_scale: float
    de_scale: float
    sigma_scale: float
    disturbance_rate: float
    disturbance_leakage: float

    @classmethod
    def from_section(cls, sec: Section, n: int) -> ElmConfig:
        """Read the ``elm:`` mapping of a controller YAML."""
        cfg = cls(
            neurons=sec.integer("neurons", 10, lo=1, hi=1000),
            seed=sec.integer("seed", 0, lo=0, hi=2**32 - 1),
            eta=sec.number("eta", lo=0.0),
            dead_zone=sec.number("dead_zone", 0.0, lo=0.0),
            leakage=sec.number("leakage", 0.0, lo=0.0),
            sigma_cap=sec.number("sigma_cap", 50.0, lo=1e-9),
            k1_min=sec.vector("k1_min", n),
            k1_max=sec.vector("k1_max", n),
            k2_min=sec.vector("k2_min", n),
            k2_max=sec.vector("k2_max", n),
            q_scale=sec.number("q_scale", np.pi, lo=1e-9),
            dq_scale=sec.number("dq_scale", 3.0, lo=1e-9),
            e_scale=sec.number("e_scale", 1.0, lo=1e-9),
            de_scale=sec.number("de_scale", 3.0, lo=1e-9),
            sigma_scale=sec.number("sigma_scale", 10.0, lo=1e-9),
            disturbance_rate=sec.number("disturbance_rate", 0.0, lo=0.0),
            disturbance_leakage=sec.number("disturbance_leakage", 0.0, lo=0.0),
        )
        sec.done()
        for name, lo, hi in (("k1", cfg.k1_min, cfg.k1_max), ("k2", cfg.k2_min, cfg.k2_max)):
            sec.require(f"{name}_min", lo, 0.0)
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                j = int(bad[0])
                raise sec.error(f"{name}_min", f"{name}_min {lo[j]:g} exceeds {name}_max {hi[j]:g} (entry {j}); "
                                               f"need 0 <= {name}_min <= {name}_max per joint")
        return cfg


class Elm:
    """Online ELM estimate of the reaching gains K̂₁, K̂₂ and the lumped disturbance Δ̂ for n joints.

    Args:
        cfg: the network and adaptation parameters.
        n: number of joints.
        k1_0, k2_0: initial gains (B̂(0)), per joint; clipped into the projection bounds.
    """

    def __init__(self, cfg: ElmConfig, n: int, k1_0: FloatArray, k2_0: FloatArray) -> None:
        self.cfg = cfg
        self.n = n
        rng = np.random.default_rng(cfg.seed)
        inputs = 5 * n
        # Uniform in ±1/√inputs keeps W_in z of order one for |z| ≲ 1 (the inputs are normalised).
        self.w_in = rng.uniform(-1.0, 1.0, (cfg.neurons, inputs)) / np.sqrt(inputs)
        self.b_in = rng.uniform(-0.5, 0.5, cfg.neurons)
        self._scale = np.repeat(
            1.0 / np.array([cfg.q_scale, cfg.dq_scale, cfg.e_scale, cfg.de_scale, cfg.sigma_scale]), n
        )
        self._b0 = np.stack([np.clip(k1_0, cfg.k1_min, cfg.k1_max), np.clip(k2_0, cfg.k2_min, cfg.k2_max)])
        self._kmin = np.stack([cfg.k1_min, cfg.k2_min])
        self._kmax = np.stack([cfg.k1_max, cfg.k2_max])
        self._w_in_scaled = self.w_in * self._scale  # W_in z with z normalised, in one product
        # the hidden layers, and the σ cap and dead zone per joint, as the compiled step takes them
        self._hidden_rows = np.zeros((2, cfg.neurons))
        self.hidden = self._hidden_rows[0]  # H of the last step over all inputs (overwritten by each update)
        self.hidden_d = self._hidden_rows[1]  # H_d over (q, q̇) alone, the learned disturbance's features
        self._cap_vec = np.full(n, cfg.sigma_cap)
        self._dead_vec = np.full(n, cfg.dead_zone)
        self._no_frozen = np.zeros(n, dtype=bool)  # (read only)
        self._h = -1.0
        self._rates = (0.0, 1.0, 0.0, 1.0)
        self.reset()

    def reset(self) -> None:
        """Output weights back to Ŵ = 0, B̂ = (K₁, K₂), Ŵ_d = 0, B̂_d = 0: the gains restart at their configured
        values and nothing is learned."""
        self.w = np.zeros((2, self.cfg.neurons, self.n))  # Ŵ₁, Ŵ₂ stacked
        self.b = self._b0.copy()  # B̂₁, B̂₂ stacked, shape (2, n)
        self.w_d = np.zeros((self.cfg.neurons, self.n))  # Ŵ_d
        self.b_d = np.zeros(self.n)  # B̂_d
        self._hidden_rows.fill(0.0)
        self.outputs = np.concatenate([self._b0, np.zeros((1, self.n))])  # K̂₁, K̂₂, Δ̂, shape (3, n)

    def kernel_args(self, dt: float, learn: bool = True) -> ElmArgs:
        """The arrays and step constants of ``kernels.elm_step`` for a step of ``dt`` [s], after its inputs
        (q, q̇, e, ė, σ) and before ``frozen``: W_in (scaled), b_in, Ŵ, B̂, B̂(0), K_min, K_max, H, the σ cap
        and dead zone, Ŵ_d, B̂_d, η/2·dt, e^(−λ dt), Γ·dt (0 unless ``learn``) and e^(−λ_d dt). The arrays are
        this object's own (updated in place by the kernel). Real-time safe: the constants are recomputed only
        when dt changes."""
        if dt != self._h:
            self._h = dt
            cfg = self.cfg
            self._rates = (0.5 * cfg.eta * dt, _decay(cfg.leakage, dt), cfg.disturbance_rate * dt,
                           _decay(cfg.disturbance_leakage, dt))
        rate, keep, rate_d, keep_d = self._rates
        return (self._w_in_scaled, self.b_in, self.w, self.b, self._b0, self._kmin, self._kmax, self._hidden_rows,
                self._cap_vec, self._dead_vec, self.w_d, self.b_d, rate, keep, rate_d if learn else 0.0, keep_d)

    def update(
        self,
        q: FloatArray,
        dq: FloatArray,
        e: FloatArray,
        de: FloatArray,
        sigma: FloatArray,
        dt: float,
        frozen: NDArray[np.bool_] | None = None,
        clamped: NDArray[np.bool_] | None = None,
    ) -> FloatArray:
        """The outputs for this step, then one adaptation step of ``dt`` [s].

        Returns (3, n): K̂₁, K̂₂, Δ̂ (a new array each call). ``frozen`` (bool, n) stops all growth on joints
        whose actuator is saturated, ``clamped`` (bool, n) Δ̂'s on joints whose reaching term is on its
        budget. Real-time safe: one compiled call (``kernels.elm_step``).
        """
        outputs = np.empty((3, self.n))
        none = self._no_frozen
        elm_step(q, dq, e, de, sigma, *self.kernel_args(dt), none if frozen is None else frozen,
                 none if clamped is None else clamped, outputs)
        self.outputs = outputs
        return outputs


def _decay(rate: float, dt: float) -> float:
    """The exact leakage factor e^(−rate·dt) of one step (1 for no leakage)."""
    return math.exp(-rate * dt) if rate > 0.0 else 1.0
