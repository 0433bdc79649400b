"""The acceleration observer (exort/controllers/accel.py): â = m + r̂, r̂ a first-order low-pass of the measured
residual Δq̇/Δt − ½(m⁺ + m). Properties derived from that recursion, not numbers from a run."""

from __future__ import annotations

import math

import numpy as np

from exort.controllers.accel import AccelerationEstimator

N, DT, FC = 5, 1e-3, 40.0


def test_model_free_it_is_a_first_order_filter_of_the_difference() -> None:
    """Without a model (m ≡ 0), under a constant acceleration a the difference reads a exactly, so the error of
    â decays by (1 − β) per step with β = 1 − exp(−2π f_c dt): after k steps it is a (1 − β)^k."""
    a = np.array([2.0, -1.0, 0.5, 0.0, 10.0])
    est = AccelerationEstimator(N, FC)
    est.reset(np.zeros(N))
    beta = 1.0 - math.exp(-2.0 * math.pi * FC * DT)
    for k in range(1, 101):
        value = est.update(a * (k * DT), DT)
        np.testing.assert_allclose(value, a * (1.0 - (1.0 - beta) ** k), rtol=1e-9, atol=1e-9)


def test_with_an_exact_model_it_has_no_lag() -> None:
    """When the model's q̈ is the true one at both ends of every period (m⁺ = m = a), the residual stays 0 and
    â = a from the first step, even for an acceleration that changes every step."""
    est = AccelerationEstimator(N, FC)
    dq = np.zeros(N)
    est.reset(dq, np.zeros(N))
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.normal(0.0, 5.0, N)
        est.expect(a)  # the model's q̈ at the start of the period, with the torque just commanded
        dq = dq + a * DT  # the plant moves with exactly that acceleration
        np.testing.assert_allclose(est.update(dq, DT, a), a, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.residual, 0.0, atol=1e-9)


def test_a_non_positive_step_changes_nothing() -> None:
    """dt <= 0 (no new measurement) returns the last estimate and leaves the state alone."""
    est = AccelerationEstimator(N, FC)
    est.reset(np.zeros(N))
    first = est.update(np.full(N, 1e-3), DT)
    obs = est.obs.copy()
    for dt in (0.0, -DT):
        np.testing.assert_array_equal(est.update(np.full(N, 5.0), dt), first)
        np.testing.assert_array_equal(est.obs, obs)
