"""Bandwidth design of the controller rows: ideal-motion floors and surface placement (the fair protocol).

The *ideal motion* of a row is its error dynamics once its surface holds, before any reaching law acts:
SMC and ASMC-FNN (s ≡ 0): ė = −α₁e; the dynamic family (σ ≡ 0): ṡ = −α₂|s|^γ sign s with s = ė + α₁e;
computed torque (exact model): ë + k_d ė + k_p e = 0; PD + g on the nominal inertia at q = 0:
M_jj ë + k_d ė + k_p e = 0. Its *floor* F is the ISE ∫ eᵀe dt of that motion from the scenario's initial
error (e₀, ė₀): no law with that surface can do better. Closed forms (t → ∞): first order e₀²/(2α);
ë + c₁ė + c₀e = 0: e₀²(c₁/(2c₀) + 1/(2c₁)) + e₀ė₀/c₀ + ė₀²/(2c₀c₁) (Lyapunov); γ ≠ 1 by quadrature.

``--bandwidth HZ`` (``bandwidth_overrides``): F* is the first-order floor at ω = 2π·HZ, and every row's
surface is scaled by one factor k (α, the reaching pole, k_p ∝ k², ...) found by bisection so that its
floor equals F*; the reaching gains scale as the time axis does (K₁ ∝ k³, K₂ ∝ k² in the dynamic law). An
ELM's learned disturbance keeps the damping of its loop s² + λs + Γ: Γ ∝ r², its leakage ∝ r, with r the
reaching pole's own (capped) scale.
Units: rad, rad/s, 1/s, ISE rad²·s. Offline work, nothing here runs in a control loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from exort.model import RobotModel
from hal.types import FloatArray

#: the poles α₁ : α₂ of the dynamic family's surfaces under the protocol (the paper's 1.5 : 0.75)
ALPHA_RATIO = 2.0
#: the highest reaching pole the scaling gives, as a share of the acceleration observer's 2π·f_c [1/s]:
#: the σ-loop must stay inside the band in which the observer measures ë (docs/controllers.md)
POLE_SHARE_OF_OBSERVER = 0.8


def first_order_floor(e0: FloatArray, alpha: FloatArray) -> float:
    """ISE of ė = −αe from e₀, summed over joints: Σ e₀²/(2α) [rad²·s]."""
    return float(np.sum(np.square(e0) / (2.0 * np.asarray(alpha, dtype=float))))


def second_order_floor(e0: FloatArray, de0: FloatArray, c1: FloatArray, c0: FloatArray) -> float:
    """ISE of ë + c₁ė + c₀e = 0 (c₀, c₁ > 0, any damping) from (e₀, ė₀), summed over joints [rad²·s]:
    x₀ᵀPx₀ with AᵀP + PA = −diag(1, 0), i.e. e₀²(c₁/(2c₀) + 1/(2c₁)) + e₀ė₀/c₀ + ė₀²/(2c₀c₁)."""
    e, de = np.asarray(e0, dtype=float), np.asarray(de0, dtype=float)
    c1, c0 = np.asarray(c1, dtype=float), np.asarray(c0, dtype=float)
    return float(np.sum(e * e * (c1 / (2 * c0) + 1 / (2 * c1)) + e * de / c0 + de * de / (2 * c0 * c1)))


def surface_decay(s0: FloatArray, alpha2: FloatArray, gamma: float, t: float) -> FloatArray:
    """s(t) of ṡ = −α₂|s|^γ sign s from s₀, in closed form: |s|^(1−γ) = |s₀|^(1−γ) − (1−γ)α₂t, and s ≡ 0
    once that reaches 0 (at t = |s₀|^(1−γ)/((1−γ)α₂), finite for γ < 1 only); s₀e^(−α₂t) for γ = 1."""
    if gamma == 1.0:
        return s0 * np.exp(-alpha2 * t)
    p = 1.0 - gamma
    mag = np.abs(s0)
    with np.errstate(divide="ignore"):
        base = np.where(mag > 0.0, mag ** p, np.inf if p < 0 else 0.0) - p * alpha2 * t
    decayed = np.where(base > 0.0, np.maximum(base, 1e-300) ** (1.0 / p), 0.0)
    return np.sign(s0) * np.where(mag > 0.0, decayed, 0.0)


def terminal_floor(e0: FloatArray, de0: FloatArray, alpha1: FloatArray, alpha2: FloatArray, gamma: float,
                   horizon: float) -> float:
    """ISE over [0, horizon] of σ ≡ 0 (ė = s − α₁e, ṡ = −α₂|s|^γ sign s) from (e₀, ė₀): s(t) in closed form
    (``surface_decay``; γ < 1 makes ṡ stiff at s = 0 for a solver), e and the ISE by quadrature."""
    e0, de0 = np.asarray(e0, dtype=float), np.asarray(de0, dtype=float)
    a1, a2 = np.broadcast_to(alpha1, e0.shape), np.broadcast_to(alpha2, e0.shape)
    s0 = de0 + a1 * e0
    n = e0.size

    def rhs(t: float, x: FloatArray) -> FloatArray:
        e = x[:n]
        return np.concatenate([surface_decay(s0, a2, gamma, t) - a1 * e, [np.dot(e, e)]])

    sol = solve_ivp(rhs, (0.0, horizon), np.concatenate([e0, [0.0]]), method="LSODA", rtol=1e-10, atol=1e-12)
    return float(sol.y[-1, -1])


def row_floor(kind: str, params: dict[str, Any], e0: FloatArray, de0: FloatArray, robot: RobotModel,
              horizon: float) -> float | None:
    """The floor F of one row (a controller config's ``type`` and ``params``), or None for a kind without
    a surface."""
    n = robot.n
    vec = lambda key: np.broadcast_to(np.asarray(params[key], dtype=float), (n,))  # noqa: E731
    if kind == "fnn" or (kind == "sliding_mode" and params.get("law") == "static"):
        return first_order_floor(e0, vec("alpha1"))
    if kind == "sliding_mode":
        gamma = float(params.get("gamma", 1.0))
        if gamma == 1.0:
            a1, a2 = vec("alpha1"), vec("alpha2")
            return second_order_floor(e0, de0, a1 + a2, a1 * a2)
        return terminal_floor(e0, de0, vec("alpha1"), vec("alpha2"), gamma, horizon)
    if kind in ("computed_torque", "pd_gravity"):
        inertia = np.diag(robot.mass_matrix(np.zeros(n))) if kind == "pd_gravity" else np.ones(n)
        return second_order_floor(e0, de0, vec("kd") / inertia, vec("kp") / inertia)
    return None


def scaled_params(kind: str, params: dict[str, Any], k: float, robot: RobotModel) -> dict[str, Any]:
    """``params`` with the row's time axis made k times faster (see the module docstring). A dynamic row's
    surface is first set to the protocol's shape α₁ = ALPHA_RATIO·α₂ around its α₂."""
    out = dict(params)
    vec = lambda key: np.broadcast_to(np.asarray(params[key], dtype=float), (robot.n,))  # noqa: E731
    scale = lambda key, p: [float(x) * k**p for x in vec(key)]  # noqa: E731
    if kind == "sliding_mode":
        dynamic = params.get("law") == "dynamic"
        base = vec("alpha2") * ALPHA_RATIO if dynamic else vec("alpha1")
        out["alpha1"] = [float(x) * k for x in base]
        if dynamic:
            out["alpha2"] = scale("alpha2", 1)
            if "reach_pole" in params:
                top = POLE_SHARE_OF_OBSERVER * 2 * math.pi * float(params.get("accel_cutoff_hz", 40.0))
                out["reach_pole"] = [min(x, top) for x in scale("reach_pole", 1)]
        kpow = (3, 2) if dynamic else (2, 1.5)
        out["k1"], out["k2"] = scale("k1", kpow[0]), scale("k2", kpow[1])
        if isinstance(params.get("elm"), dict):
            elm = dict(params["elm"])
            for key, p in (("k1_min", kpow[0]), ("k1_max", kpow[0]), ("k2_min", kpow[1]), ("k2_max", kpow[1])):
                elm[key] = [float(x) * k**p for x in np.broadcast_to(np.asarray(elm[key], dtype=float), (robot.n,))]
            pole = float(np.min(np.divide(out["reach_pole"], vec("reach_pole")))) if "reach_pole" in params else k
            for key, p in (("disturbance_rate", 2), ("disturbance_leakage", 1)):
                if key in elm:
                    elm[key] = float(elm[key]) * pole**p
            out["elm"] = elm
    elif kind == "fnn":
        out["alpha1"], out["k_s"], out["k_r"] = scale("alpha1", 1), scale("k_s", 1), scale("k_r", 2)
    elif kind in ("computed_torque", "pd_gravity"):
        out["kp"], out["kd"] = scale("kp", 2), scale("kd", 1)
    return out


def bandwidth_overrides(kind: str, params: dict[str, Any], e0: FloatArray, de0: FloatArray, robot: RobotModel,
                        bandwidth_hz: float, horizon: float) -> tuple[dict[str, Any], float]:
    """The row's params placed so that its floor equals F* = first-order floor at 2π·``bandwidth_hz``,
    and F*. A kind without a surface is returned unchanged."""
    target = first_order_floor(e0, np.full(robot.n, 2 * math.pi * bandwidth_hz))
    if row_floor(kind, params, e0, de0, robot, horizon) is None:
        return dict(params), target
    floor = lambda log_k: row_floor(kind, scaled_params(kind, params, math.exp(log_k), robot),  # noqa: E731
                                    e0, de0, robot, horizon)
    lo, hi = -12.0, 12.0  # the floor falls as k grows; bisection on ln k
    for _ in range(32):  # ln k to 24·2⁻³² ≈ 6e-9
        mid = 0.5 * (lo + hi)
        value = floor(mid)
        assert value is not None
        lo, hi = (mid, hi) if value > target else (lo, mid)
    return scaled_params(kind, params, math.exp(0.5 * (lo + hi)), robot), target
