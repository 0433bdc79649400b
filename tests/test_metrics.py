"""Indices on closed-form signals."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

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


def test_ise_after_the_transient_of_a_decaying_exponential() -> None:
    """ISE_5 = ∫₅^T e0² exp(−2t/τ) dt = e0² τ/2 (exp(−10/τ) − exp(−2T/τ))."""
    e0, tau = 0.5, 1.3
    e = np.column_stack([e0 * np.exp(-t / tau), np.zeros_like(t)])
    exact = e0**2 * tau / 2 * (math.exp(-2 * metrics.TRANSIENT_S / tau) - math.exp(-2 * T / tau))
    assert math.isclose(metrics.ise_after(t, e), exact, rel_tol=1e-6)
    assert metrics.ise_after(t, e) < metrics.ise(t, e)
    assert math.isnan(metrics.ise_after(t[t < 4.0], e[t < 4.0]))


def test_rms_over_the_last_quarter_sees_only_the_last_quarter() -> None:
    c = 0.02
    e = np.where((t >= 0.75 * T)[:, None], c, 3.0) * np.ones((1, 2))
    assert math.isclose(metrics.rms_last_quarter(t, e), math.sqrt(2) * c, rel_tol=1e-12)


DT, PEAK, RATE = 1e-3, np.array([10.0, 10.0]), np.array([800.0, 800.0])


@given(n0=st.integers(1, 50), n1=st.integers(0, 11), n2=st.integers(1, 50), n3=st.integers(0, 40))
def test_saturated_counts_the_samples_on_the_rate_or_the_peak(n0: int, n1: int, n2: int, n3: int) -> None:
    """Joint 0 ramps at exactly its rate limit for n1 samples, then back at half of it; afterwards joint 1
    creeps at a quarter of its rate limit to its peak torque, holds it n3 samples, and creeps back. On a limit:
    the n1 ramp samples, the sample that reaches the peak and the n3 held ones."""
    step = RATE[0] * DT
    ramp = step * np.arange(1, n1 + 1)
    top = ramp[-1] if n1 else 0.0
    down = np.arange(top, 0.0, -step / 2)[1:]
    j0 = np.concatenate([np.zeros(n0), ramp, down, np.zeros(n2)])
    creep = np.linspace(0.0, PEAK[1], 41)[1:]  # 0.25 N·m per sample = a quarter of the rate limit
    j1 = np.concatenate([creep, np.full(n3, PEAK[1]), creep[::-1][1:], np.zeros(n2)])
    u = np.zeros((j0.size + j1.size, 2))
    u[: j0.size, 0] = j0
    u[j0.size:, 1] = j1
    tt = DT * np.arange(u.shape[0])
    expected = (n1 + 1 + n3) / u.shape[0]
    assert math.isclose(metrics.saturated_share(tt, u, PEAK, RATE), expected, rel_tol=1e-12)
    assert math.isclose(metrics.saturated_share(tt, -u, PEAK, RATE), expected, rel_tol=1e-12)


def test_saturated_of_a_bang_bang_torque_is_every_sample_but_the_first() -> None:
    u = np.where(np.arange(1001) % 2 == 0, 1.0, -1.0)[:, None] * np.ones((1, 2))
    tt = DT * np.arange(1001)
    assert math.isclose(metrics.saturated_share(tt, u, PEAK, RATE), 1000 / 1001)


def test_failure_after_the_transient_and_on_non_finite_samples() -> None:
    q_d = np.zeros((t.size, 2))
    before = np.where((t < metrics.TRANSIENT_S)[:, None], 3.0, 0.0) * np.ones((1, 2))
    u = np.zeros_like(q_d)
    assert metrics.failure(t, before, q_d, u, diverged=False) is None  # a large transient is not a failure
    for peak, failed in ((0.9 * metrics.FAIL_RAD, False), (1.1 * metrics.FAIL_RAD, True)):
        q = q_d.copy()
        q[t.size - 10, 1] = peak
        assert (metrics.failure(t, q, q_d, u, diverged=False) is not None) is failed
    q = q_d.copy()
    q[3, 0] = np.nan
    assert "non-finite" in str(metrics.failure(t, q, q_d, u, diverged=False))
    assert "diverged" in str(metrics.failure(t, q_d, q_d, u, diverged=True))


def test_recovery_after_step_loads_of_exponential_decays() -> None:
    """After each onset t_i the error jumps to A_i and decays with τ: back within tol after τ ln(A_i / tol); the
    worst onset counts. A window that ends outside tol is no recovery; no onset, no index."""
    tau, tol = 0.2, metrics.RECOVERY_RAD
    onsets, peaks = (2.0, 5.0, 8.0), (0.02, 0.08, 0.04)
    e = np.zeros((t.size, 2))
    for t0, a in zip(onsets, peaks, strict=True):
        after = t >= t0
        e[after, 1] = a * np.exp(-(t[after] - t0) / tau)  # each onset's decay replaces the last one's
    expected = tau * math.log(max(peaks) / tol)
    assert math.isclose(metrics.recovery_time(t, e, onsets), expected, abs_tol=2e-4)
    # told of the first onset only, its window runs to the end: out again at 5 s, back 0.4159 s after 8 s
    last = onsets[-1] + tau * math.log(peaks[-1] / tol)
    assert math.isclose(metrics.recovery_time(t, e, onsets[:1]), last - onsets[0], abs_tol=2e-4)
    slow = e.copy()
    slow[t >= 8.0, 1] = 0.04  # the last step is never recovered from
    assert math.isnan(metrics.recovery_time(t, slow, onsets))
    assert math.isnan(metrics.recovery_time(t, e, ()))
    assert math.isnan(metrics.recovery_time(t, e, (T + 1.0,)))
