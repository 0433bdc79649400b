"""The ELM gain adapter: sign of adaptation, dead zone, projection bounds, leakage, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exort.controllers.elm import Elm, ElmConfig
from hal.config_section import Section

N = 5


def _cfg(**changes: object) -> ElmConfig:
    raw: dict[str, object] = {"neurons": 10, "seed": 3, "eta": 5.0, "dead_zone": 0.1, "leakage": 0.0,
                              "k1_min": 2.0, "k1_max": 20.0, "k2_min": 1.0, "k2_max": 8.0}
    raw.update(changes)
    return ElmConfig.from_section(Section(raw, "test.yaml", "params.elm"), N)


def _drive(elm: Elm, sigma: np.ndarray, steps: int, dt: float = 1e-3,
           frozen: np.ndarray | None = None) -> np.ndarray:
    rng = np.random.default_rng(0)
    gains = np.zeros((steps, 3, N))
    for k in range(steps):
        q, dq, e, de = rng.uniform(-1, 1, (4, N))
        gains[k] = elm.update(q, dq, e, de, sigma, dt, frozen)
    return gains


def test_gains_start_at_the_configured_constants() -> None:
    elm = Elm(_cfg(), N, np.full(N, 9.5), np.full(N, 7.1))
    g = elm.update(*np.zeros((5, N)), 1e-3)
    assert np.allclose(g[0], 9.5) and np.allclose(g[1], 7.1)


def test_gains_grow_with_sigma_and_stay_inside_the_projection_bounds() -> None:
    """Sustained |σ| outside the dead zone: K̂ rises monotonically (eq. 34-37 with the corrected sign) and
    saturates at K_max, never beyond; larger |σ| grows them faster."""
    cfg = _cfg()
    elm = Elm(cfg, N, np.full(N, 3.0), np.full(N, 1.5))
    sigma = np.array([0.5, -1.0, 2.0, -4.0, 8.0])
    g = _drive(elm, sigma, 4000)
    assert np.all(g[:, 0] >= cfg.k1_min - 1e-12) and np.all(g[:, 0] <= cfg.k1_max + 1e-12)
    assert np.all(g[:, 1] >= cfg.k2_min - 1e-12) and np.all(g[:, 1] <= cfg.k2_max + 1e-12)
    b_growth = elm.b - np.stack([np.full(N, 3.0), np.full(N, 1.5)])
    assert np.all(b_growth >= 0)
    early = g[200, 0] - 3.0
    assert np.all(np.diff(early[:4]) >= 0)  # |σ| increases along the joints, so does the early growth
    assert np.allclose(g[-1, 0, 2:], cfg.k1_max[2:])  # the large-|σ| joints reached the upper bound
    # projection: growth stops while Ŵᵀ H + B̂ ≥ K_max; since Ŵ, H ≥ 0 that caps B̂ at K_max plus one step
    _drive(elm, sigma, 4000)
    one_step = 0.5 * cfg.eta * 1e-3 * np.abs(sigma) ** np.array([[1.0], [1.5]])
    kmax = np.stack([cfg.k1_max, cfg.k2_max])
    assert np.all(elm.b <= kmax + one_step + 1e-12)


def test_no_growth_inside_the_dead_zone_or_on_a_frozen_joint() -> None:
    cfg = _cfg()
    elm = Elm(cfg, N, np.full(N, 3.0), np.full(N, 1.5))
    _drive(elm, np.full(N, 0.5 * cfg.dead_zone), 1000)
    assert np.array_equal(elm.w, np.zeros_like(elm.w))
    frozen = np.array([True, False, True, False, True])
    _drive(elm, np.full(N, 2.0), 1000, frozen=frozen)
    assert np.all(elm.w[:, :, frozen] == 0) and np.all(elm.b[:, frozen] == elm._b0[:, frozen])
    assert np.all(elm.b[:, ~frozen] > elm._b0[:, ~frozen])


def test_leakage_pulls_the_gains_back_once_sigma_is_small() -> None:
    cfg = _cfg(leakage=2.0)
    elm = Elm(cfg, N, np.full(N, 3.0), np.full(N, 1.5))
    g_up = _drive(elm, np.full(N, 3.0), 1000)[-1]
    assert np.all(g_up[0] > 3.0)
    g_down = _drive(elm, np.zeros(N), 3000)[-1]  # 3 s at λ = 2/s: e^-6 of the excess remains
    assert np.all(g_down[0] - 3.0 < 0.01 * (g_up[0] - 3.0))


def test_deterministic_for_a_seed_and_different_across_seeds() -> None:
    a = Elm(_cfg(seed=11), N, np.full(N, 3.0), np.full(N, 1.5))
    b = Elm(_cfg(seed=11), N, np.full(N, 3.0), np.full(N, 1.5))
    c = Elm(_cfg(seed=12), N, np.full(N, 3.0), np.full(N, 1.5))
    sigma = np.array([0.5, -1.0, 2.0, -4.0, 8.0])
    ga, gb = (_drive(x, sigma, 300) for x in (a, b))
    assert np.array_equal(a.w_in, b.w_in) and np.array_equal(ga, gb)
    assert not np.array_equal(a.w_in, c.w_in)
    assert a.w_in.shape == (10, 5 * N) and a.hidden.shape == (10,)
    assert np.all(a.hidden >= 0)  # ReLU


def test_inputs_are_normalised_so_large_states_do_not_blow_up_the_hidden_layer() -> None:
    elm = Elm(_cfg(), N, np.full(N, 3.0), np.full(N, 1.5))
    q, dq, e, de, sigma = np.full(N, np.pi), np.full(N, 3.0), np.ones(N), np.full(N, 3.0), np.full(N, 10.0)
    elm.update(q, dq, e, de, sigma, 1e-3)
    # |W_in z| ≤ Σ|W_in| |z| with |z_j| = 1 and |W_in| ≤ 1/√25, plus |b_in| ≤ 0.5
    assert np.all(elm.hidden <= 25 / 5 + 0.5 + 1e-12)


def test_config_refuses_inverted_bounds() -> None:
    with pytest.raises(ValueError, match="k1_min"):
        _cfg(k1_min=30.0)


@pytest.mark.parametrize("leak_dt", [0.5, 1.5, 3.0])
def test_leakage_only_ever_shrinks_the_learned_part_whatever_its_rate_times_dt(leak_dt: float) -> None:
    """Leakage is the decay Ŵ̇ = −λŴ, Ḃ = −λ(B̂ − B̂(0)). Ŵ and B̂ − B̂(0) start at 0 and only grow by
    terms ≥ 0, so with σ inside the dead zone each step must shrink them towards 0 without changing sign,
    for any λ·dt (a slow loop, a large λ), and the gains stay finite and inside their bounds. (The
    explicit step 1 − λ·dt overshot past λ·dt = 1 and diverged, to NaN gains, past 2.)"""
    dt = 1e-3
    cfg = _cfg(leakage=leak_dt / dt)
    elm = Elm(cfg, N, np.full(N, 3.0), np.full(N, 1.5))
    elm.update(*np.full((4, N), 0.5), np.full(N, 50.0), dt)  # one step of large |σ|: the weights grow
    w, b = elm.w.copy(), elm.b - elm._b0
    assert np.abs(w).max() > 0 and np.abs(b).max() > 0
    for _ in range(2000):
        g = elm.update(*np.full((4, N), 0.5), np.zeros(N), dt)
        assert np.all(g[0] >= cfg.k1_min) and np.all(g[0] <= cfg.k1_max)
        assert np.all(g[1] >= cfg.k2_min) and np.all(g[1] <= cfg.k2_max)
        assert np.all((elm.w >= 0) & (elm.w <= w))
        assert np.all((elm.b - elm._b0 >= 0) & (elm.b - elm._b0 <= b))
        w, b = elm.w.copy(), elm.b - elm._b0


def _disturbance_elm(rate: float, leakage: float = 0.0) -> Elm:
    return Elm(_cfg(disturbance_rate=rate, disturbance_leakage=leakage), N, np.full(N, 3.0), np.full(N, 1.5))


def test_no_disturbance_is_learned_by_default() -> None:
    elm = Elm(_cfg(), N, np.full(N, 3.0), np.full(N, 1.5))
    out = _drive(elm, np.full(N, 2.0), 500)
    assert np.all(out[:, 2] == 0.0) and not elm.w_d.any() and not elm.b_d.any()


def test_the_learned_disturbance_follows_the_gradient_law_of_its_lyapunov_function() -> None:
    """σ̇ = −λσ + Δ − Δ̂ with Δ = W*ᵀφ + B*φ₀ in the ELM's own unit features (φ, φ₀). The law Ŵ̇_d = Γφσ,
    Ḃ_d = Γφ₀σ makes V = ½|σ|² + ½(|W̃|² + |B̃|²)/Γ fall at V̇ = −λ|σ|²; by forward Euler each step changes V by
    exactly −λh|σ|² + ½h²|σ̇|² + ½Γh²|σ|² (per joint, |(φ, φ₀)| = 1). Since V ≥ 0, Σλh|σ|² stays bounded and
    σ → 0 (Barbalat), where without learning σ follows Δ/λ for ever: over the last period the learned loop's
    σ is a fraction of the unlearned one's."""
    rate, lam, h = 400.0, 20.0, 1e-3
    elm = _disturbance_elm(rate)
    rng = np.random.default_rng(5)
    w_true, b_true = rng.normal(0.0, 3.0, (10, N)), rng.normal(0.0, 3.0, N)
    sigma, unlearned = np.zeros(N), np.zeros(N)
    rms, rms_unlearned = [], []

    def lyapunov(sigma: np.ndarray) -> np.ndarray:
        w_err, b_err = w_true - elm.w_d, b_true - elm.b_d
        return 0.5 * (sigma**2 + ((w_err**2).sum(axis=0) + b_err**2) / rate)

    for k in range(20000):
        t = k * h
        q = 0.8 * np.sin(2 * np.pi * 0.5 * t + np.arange(N))
        dq = 0.8 * np.pi * np.cos(2 * np.pi * 0.5 * t + np.arange(N))
        v_before = lyapunov(sigma)
        d_hat = elm.update(q, dq, np.zeros(N), np.zeros(N), sigma, h)[2]
        phi = elm.hidden_d
        bias = math.sqrt(1.0 - phi @ phi)  # the unit vector's last entry
        assert 0.0 < bias <= 1.0
        delta = phi @ w_true + bias * b_true
        ds = -lam * sigma + delta - d_hat
        change = -lam * h * sigma**2 + 0.5 * h**2 * ds**2 + 0.5 * rate * h**2 * sigma**2
        unlearned = unlearned + h * (-lam * unlearned + delta)
        sigma = sigma + h * ds
        np.testing.assert_allclose(lyapunov(sigma) - v_before, change, rtol=1e-6, atol=1e-12)
        rms.append(np.sqrt(np.mean(sigma**2)))
        rms_unlearned.append(np.sqrt(np.mean(unlearned**2)))
    last, last_unlearned = np.mean(rms[-2000:]), np.mean(rms_unlearned[-2000:])  # the last period (2 s)
    assert last < 0.5 * last_unlearned


def test_the_learned_disturbance_holds_on_frozen_or_clamped_joints() -> None:
    elm = _disturbance_elm(100.0)
    frozen = np.array([True, False, False, False, False])
    clamped = np.array([False, False, True, False, False])
    for _ in range(200):
        elm.update(*np.full((4, N), 0.5), np.full(N, 2.0), 1e-3, frozen, clamped)
    held = frozen | clamped
    assert not elm.w_d[:, held].any() and not elm.b_d[held].any()
    assert np.all(elm.b_d[~held] > 0.0)  # σ > 0 made Δ̂ grow on the others


def test_the_learned_disturbance_leaks_to_zero_exactly() -> None:
    """With σ = 0 only the leakage acts: Ŵ_d, B̂_d × e^(−λ_d T) after T, for any λ_d·dt."""
    leak, dt = 4.0, 1e-3
    elm = _disturbance_elm(100.0, leak)
    elm.update(*np.full((4, N), 0.5), np.full(N, 2.0), dt)
    w, b = elm.w_d.copy(), elm.b_d.copy()
    assert np.abs(b).min() > 0.0
    steps = 500
    for _ in range(steps):
        elm.update(*np.full((4, N), 0.5), np.zeros(N), dt)
    decay = math.exp(-leak * dt) ** steps
    np.testing.assert_allclose(elm.w_d, w * decay, rtol=1e-9)
    np.testing.assert_allclose(elm.b_d, b * decay, rtol=1e-9)
