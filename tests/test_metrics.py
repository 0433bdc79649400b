"""Indices on closed-form signals."""

from __future__ import annotations

import math

import numpy as np

from exort.research import metrics

T = 10.0
t = np.linspace(0.0, T, 100_001)


def test_ise_and_itse_of_a_decaying_exponential() -> None:
    e0, tau = 0.5, 0.7
    e = np.column_stack([e0 * np.exp(-t / tau), np.zeros_like(t)])
    assert math.isclose(metrics.ise(t, e), e0**2 * tau / 2 * (1 - math.exp(-2 * T / tau)), rel_tol=1e-6)
    # ∫ t e0² exp(−2t/τ) dt on [0, ∞) = e0² τ² / 4 (the tail beyond T is negligible here)
    assert math.isclose(metrics.itse(t, e), e0**2 * tau**2 / 4, rel_tol=1e-6)


def test_control_energy_of_a_sinusoid() -> None:
    u = np.column_stack([np.sin(t), 2 * np.cos(t)])
    exact = (T / 2 - math.sin(2 * T) / 4) + 4 * (T / 2 + math.sin(2 * T) / 4)
    assert math.isclose(metrics.control_energy(t, u), exact, rel_tol=1e-8)


def test_total_variation_and_du_rms_of_a_sinusoid() -> None:
    a, w = 2.0, 2 * math.pi  # one period per second: variation 4a per period
    u = (a * np.sin(w * t))[:, None]
    assert math.isclose(metrics.total_variation_rate(t, u), 4 * a, rel_tol=1e-6)
    assert math.isclose(metrics.du_rms(t, u), a * w / math.sqrt(2), rel_tol=1e-4)


def test_total_variation_of_a_bang_bang_signal_counts_every_switch() -> None:
    u = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)[:, None]
    assert math.isclose(metrics.total_variation_rate(t, u), 2.0 * (t.size - 1) / T)


def test_acm_as_printed_reduces_to_the_reference_norm_without_error() -> None:
    q_d = np.column_stack([np.sin(t), np.cos(t)])  # ‖q_d‖ = 1
    assert math.isclose(metrics.acm_as_printed(np.zeros_like(q_d), q_d), 1.0, rel_tol=1e-12)


def test_peak_error_after_and_settling_time() -> None:
    e0, tau, tol = 0.5, 0.7, 0.01
    e = (e0 * np.exp(-t / tau))[:, None]
    assert math.isclose(metrics.peak_error_after(t, e, 5.0), e0 * math.exp(-5.0 / tau), rel_tol=1e-4)
    assert math.isclose(metrics.settling_time(t, e, tol), tau * math.log(e0 / tol), abs_tol=2e-4)
    growing = (1e-3 * np.exp(t))[:, None]
    assert math.isnan(metrics.settling_time(t, growing, tol))


def test_tracking_indices_keys() -> None:
    q_d = np.column_stack([np.sin(t)] * 5)
    q = q_d + 0.01
    u = np.ones_like(q)
    idx = metrics.tracking_indices(t, q, q_d, u)
    assert tuple(idx) == metrics.INDEX_NAMES
    assert math.isclose(idx["ISE"], 5 * 1e-4 * T, rel_tol=1e-9)


def test_a_run_that_diverged_in_its_first_step_has_nan_indices() -> None:
    """A diverged run may keep fewer than two samples: every index is NaN, nothing raises."""
    for k in (0, 1):
        t, x = np.zeros(k), np.zeros((k, 5))
        out = metrics.tracking_indices(t, x, x, x)
        assert set(out) == set(metrics.INDEX_NAMES) and all(np.isnan(v) for v in out.values())
    assert np.isnan(metrics.settling_time(np.zeros(0), np.zeros((0, 5))))
