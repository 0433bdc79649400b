"""The actuator-aware reaching law of the dynamic family: the torque-rate bound for any state (huge σ
included), the integral-like action under a step load, anti-windup under saturation, and the
ideal-motion floors of ``exort.controllers.design`` against their closed forms."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.sim_backend.build import make_plant
from exort.controllers import kernels, make_controller
from exort.controllers.design import (
    bandwidth_overrides,
    first_order_floor,
    row_floor,
    scaled_params,
    second_order_floor,
    surface_decay,
    terminal_floor,
)
from exort.controllers.elm import ElmConfig
from exort.controllers.sliding_mode import SlidingMode, derived_sigma_cap, sampled_sigma_cap
from exort.model import RobotModel
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState

FOREARM = 4


def _law(robot: RobotModel, *, gains: float, exponential: bool, bounded: bool = True,
         learned: bool = False) -> SlidingMode:
    """A DTSMC at the shipped surface with reaching gains ``gains`` (0: no reaching term), with an ELM that
    learns the disturbance when ``learned``."""
    k3 = np.full(robot.n, 1.9) if exponential else None
    elm = None
    if learned:
        raw = {"eta": 1.0, "k1_min": gains, "k1_max": gains, "k2_min": gains, "k2_max": gains,
               "disturbance_rate": 1e4}
        elm = ElmConfig.from_section(Section(raw, "test.yaml", "params.elm"), robot.n)
    return SlidingMode(robot, "law", dynamic=True, alpha1=np.full(robot.n, 20.0), alpha2=np.full(robot.n, 10.0),
                       gamma=1.3, k1=np.full(robot.n, gains), k2=np.full(robot.n, gains), k3=k3, sigma_cap=30.0,
                       reach_pole=np.full(robot.n, 60.0) if bounded else None,
                       reach_share=0.5 if bounded else None, elm=elm)


def _state(q: FloatArray, dq: FloatArray, stamp: int) -> JointState:
    s = JointState.zeros(q.size)
    s.q, s.dq, s.stamp_ns = q.copy(), dq.copy(), stamp
    return s


def _u_dot(ctl: SlidingMode, q: FloatArray, dq0: FloatArray, dq1: FloatArray, ref: Reference,
           learned: float = 0.0) -> FloatArray:
    """u̇ [N·m/s] of one step from a reset at (q, q̇₀) to the measurement (q, q̇₁) 1 ms later: the velocity
    jump puts |ë|, and so |σ|, near |q̇₁ − q̇₀|/1 ms (up to 10⁶ rad/s²). ``learned`` [rad/s³] is put into
    the ELM's learned disturbance Δ̂ after the reset."""
    ctl.reset(_state(q, dq0, 0), ref)
    if ctl.elm is not None:
        ctl.elm.b_d[:] = learned
    ctl.update(0.001, _state(q, dq1, 1), ref, 0.001)
    return ctl.diagnostics()["u_dot"]


vectors = st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5).map(np.array)


@settings(max_examples=60, deadline=None)
@given(q=vectors, dq0=vectors, jump=vectors, scale=st.sampled_from([1e-3, 1.0, 30.0, 1e3]),
       learned=st.sampled_from([None, 0.0, 1e9, -1e9]))
def test_reaching_term_takes_at_most_its_torque_rate_budget(robot: RobotModel, q: FloatArray, dq0: FloatArray,
                                                            jump: FloatArray, scale: float,
                                                            learned: float | None) -> None:
    """|u̇ − u̇(no reaching term)|_j ≤ Σ_k |M_jk| · share · R_k / M_kk (docs/controllers.md), whatever σ:
    the exponential term, the switching gains and an ELM's learned disturbance Δ̂ (``learned``, up to
    ±10⁹ rad/s³) never push u̇ further than their share of the rate limit."""
    ref = Reference(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5))
    law = _law(robot, gains=500.0, exponential=True, learned=learned is not None)
    free = _law(robot, gains=0.0, exponential=False)
    dq1 = dq0 + scale * jump
    u_dot, u_dot_free = _u_dot(law, q, dq0, dq1, ref, learned or 0.0), _u_dot(free, q, dq0, dq1, ref)
    m = robot.mass_matrix(q)
    budget = np.abs(m) @ (0.5 * robot.torque_rate_limit / np.diag(m))
    assert np.all(np.abs(u_dot - u_dot_free) <= budget * (1 + 1e-9) + 1e-9)
    assert np.all(np.abs(u_dot) <= robot.torque_rate_limit)


def test_the_printed_law_has_no_such_bound(robot: RobotModel) -> None:
    """The printed law (``bounded: false``) under the same huge σ: its exponential term alone asks for far
    more than the budget (so the bound above is the design's, not the rate clamp's)."""
    ref = Reference(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5))
    q, dq0, dq1 = np.zeros(5), np.zeros(5), np.full(5, 0.5)
    law = _law(robot, gains=500.0, exponential=True, bounded=False)
    free = _law(robot, gains=0.0, exponential=False, bounded=False)
    m = robot.mass_matrix(q)
    budget = np.abs(m) @ (0.5 * robot.torque_rate_limit / np.diag(m))
    assert np.any(np.abs(_u_dot(law, q, dq0, dq1, ref) - _u_dot(free, q, dq0, dq1, ref)) > budget)


def _hold_posture(ctl: SlidingMode, robot: RobotModel, load: Callable[[float], FloatArray], seconds: float
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Hold q_d = 0.3 rad on every joint against the external torque ``load(t)`` [N·m] at 1 kHz (plant at
    5 kHz, torque rate limited as the safety limiter does): the times, errors and torques."""
    q_d = np.full(robot.n, 0.3)
    ref = Reference(q_d, np.zeros(robot.n), np.zeros(robot.n), np.zeros(robot.n))
    plant = make_plant(robot, rate_hz=5000.0, joint_torque=load)
    plant.reset(q_d, np.zeros(robot.n))
    plant.set_brakes(False)
    dt, steps = 0.001, round(seconds / 0.001)
    ctl.reset(_state(q_d, np.zeros(robot.n), 0), ref)
    tau = ctl.u.copy()
    ts, es, us = np.empty(steps), np.empty((steps, robot.n)), np.empty((steps, robot.n))
    for k in range(steps):
        plant.step(tau, dt)
        q, dq = plant.measure()
        cmd = ctl.update((k + 1) * dt, _state(q, dq, k + 1), ref, dt)
        step = np.clip(cmd - tau, -robot.torque_rate_limit * dt, robot.torque_rate_limit * dt)
        tau = np.clip(tau + step, -robot.torque_peak, robot.torque_peak)
        ctl.track(tau)
        ts[k], es[k], us[k] = (k + 1) * dt, q - q_d, ctl.u
    return ts, es, us


@pytest.mark.parametrize("load_nm", [1.0, 5.0])
def test_the_error_returns_to_zero_after_a_step_load(robot: RobotModel, load_nm: float) -> None:
    """A constant load on the forearm from t = 0.5 s: the shipped ADTSMC is back within 0.005 rad within
    1 s, and then keeps going to zero (integral-like action of u = ∫u̇; PD would keep an offset)."""
    ctl = make_controller("adtsmc_exp", robot)
    assert isinstance(ctl, SlidingMode)
    load = np.zeros(robot.n)
    load[FOREARM] = load_nm
    t, e, _ = _hold_posture(ctl, robot, lambda t: load if t >= 0.5 else np.zeros(robot.n), 3.0)
    assert np.abs(e[t >= 1.5]).max() < 0.005
    assert np.abs(e[t >= 2.5]).max() < 0.2 * np.abs(e[(t > 0.5) & (t < 1.5)]).max()


def test_anti_windup_keeps_u_bounded_and_recovers_from_saturation(robot: RobotModel) -> None:
    """A load beyond the forearm's peak torque for 0.2 s saturates it; u stays within the peak torque all
    along (no wind-up), and once the load drops below the peak the error is back within 0.005 rad in 1 s."""
    ctl = make_controller("adtsmc_exp", robot)
    assert isinstance(ctl, SlidingMode)
    peak = robot.torque_peak[FOREARM]
    load = np.zeros(robot.n)
    load[FOREARM] = 1.3 * peak
    t, e, u = _hold_posture(ctl, robot, lambda t: load if 0.5 <= t < 0.7 else np.zeros(robot.n), 2.5)
    during = (t > 0.5) & (t < 0.7)
    assert np.any(np.abs(u[during, FOREARM]) >= peak * (1 - 1e-12)), "the load must saturate the forearm"
    assert np.all(np.abs(u) <= robot.torque_peak)
    assert np.abs(e[t >= 1.7]).max() < 0.005


@settings(max_examples=200, deadline=None)
@given(sigma=st.floats(1e-6, 1e6), k1=st.floats(0.0, 1e4), k2=st.floats(0.0, 1e5), k3=st.floats(1.01, 3.0),
       pole=st.floats(5.0, 200.0), h=st.sampled_from([2e-4, 1e-3, 2e-3]))
def test_the_sampled_reaching_step_never_crosses_zero(sigma: float, k1: float, k2: float, k3: float, pole: float,
                                                      h: float) -> None:
    """With the exponent capped by ``sampled_sigma_cap``, one period of the reaching term,
    σ − h·reach(σ), lands between 0 and σ for any σ and any gains: no overshoot, so no period-2 chatter
    across the boundary layer (docs/controllers.md, "Sampled exponent cap")."""
    cap = float(sampled_sigma_cap(np.array([k3]), np.array([pole]), h)[0])
    r = kernels.reach_one(sigma, k1, k2, math.log(k3), cap, pole, True)
    assert 0.0 <= sigma - h * r <= sigma


def test_the_budget_cap_alone_overshoots(robot: RobotModel) -> None:
    """The cap the torque-rate budget gives by itself (``derived_sigma_cap``: 11.4 on the forearm for
    K₃ = 2.56) lets one step at 1 kHz throw σ just under it far past 0, which is why the law also takes the
    sampled cap."""
    k3, pole, h = 2.558, 174.4, 1e-3
    cap = float(derived_sigma_cap(robot, 0.5 * np.asarray(robot.torque_rate_limit), np.full(robot.n, k3))[FOREARM])
    sigma = 0.97 * cap
    r = kernels.reach_one(sigma, 0.0, 0.0, math.log(k3), cap, pole, True)
    assert sigma - h * r < -sigma


def test_a_step_load_on_the_forearm_does_not_chatter(robot: RobotModel) -> None:
    """rehab_family#5 puts +4.64 N·m on the forearm (46 % of its peak) at 9.687 s. Half a second on, the
    shipped ADTSMC's forearm command moves by far less per period than the reaching budget κ·R·h (a
    bang-bang across the boundary layer moves it by about that every period)."""
    sc = load_scenario("rehab_family#5").replace(duration=11.0)
    r = simulate(sc, "adtsmc_exp", robot)
    after = r.t[1:] >= sc.step_start[FOREARM] + 0.5
    du = np.abs(np.diff(r.tau[:, FOREARM]))[after]
    assert du.max() < 0.1 * 0.5 * robot.torque_rate_limit[FOREARM] * 1e-3


# ---- ideal-motion floors ----------------------------------------------------------------------------------
errors = st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5).map(np.array)
poles = st.floats(0.5, 80.0)


@settings(max_examples=30, deadline=None)
@given(e0=errors, de0=errors, a1=poles, a2=poles)
def test_plain_surface_floor_matches_its_closed_form(e0: FloatArray, de0: FloatArray, a1: float, a2: float) -> None:
    """σ ≡ 0 with γ = 1 is ë + (α₁+α₂)ė + α₁α₂e = 0: the quadrature of the surface ODE (γ = 1) equals the
    closed form e₀²(c₁/(2c₀) + 1/(2c₁)) + e₀ė₀/c₀ + ė₀²/(2c₀c₁), repeated poles included."""
    horizon = 40.0 / min(a1, a2)
    numeric = terminal_floor(e0, de0, np.full(5, a1), np.full(5, a2), 1.0, horizon)
    closed = second_order_floor(e0, de0, np.full(5, a1 + a2), np.full(5, a1 * a2))
    assert closed == pytest.approx(numeric, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("gamma", [0.6, 1.0, 1.3])
def test_the_surface_decays_as_its_ode_says_and_terminally_below_one(gamma: float) -> None:
    """s(t) of ``surface_decay`` solves ṡ = −α₂|s|^γ sign s (central differences), and for γ < 1 it is 0 from
    t = |s₀|^(1−γ)/((1−γ)α₂) on (finite-time), while for γ ≥ 1 it never reaches 0."""
    s0, a2 = np.array([2.0, -0.5, 0.0, 1e-3, -30.0]), np.full(5, 10.0)
    h = 1e-6
    for t in (0.01, 0.05, 0.2):
        s = surface_decay(s0, a2, gamma, t)
        ds = (surface_decay(s0, a2, gamma, t + h) - surface_decay(s0, a2, gamma, t - h)) / (2 * h)
        assert ds == pytest.approx(-a2 * np.abs(s) ** gamma * np.sign(s), rel=1e-4, abs=1e-6)
    late = surface_decay(s0, a2, gamma, 5.0)
    if gamma < 1.0:
        reach = np.abs(s0) ** (1 - gamma) / ((1 - gamma) * a2)
        assert np.all(surface_decay(s0, a2, gamma, float(reach.max()) + 1e-9) == 0.0)
        assert np.all(np.abs(surface_decay(s0, a2, gamma, 0.9 * float(reach[0]))[[0]]) > 0.0)
    else:
        assert np.all(np.abs(late[s0 != 0]) > 0.0) and late[2] == 0.0


def test_a_terminal_floor_below_one_matches_the_euler_motion() -> None:
    """γ = 0.6 (finite-time s): the floor equals a fine explicit-Euler integration of σ ≡ 0."""
    e0, de0 = np.array([0.6, -0.9, 0.9, -0.6, 0.6]), np.array([-0.8, -0.3, 0.3, 0.8, 0.8])
    a1, a2, gamma, dt, horizon = 20.0, 10.0, 0.6, 2e-5, 1.0
    e, s, ise = e0.copy(), de0 + a1 * e0, 0.0
    for _ in range(round(horizon / dt)):
        ise += float(e @ e) * dt
        s, e = s - dt * a2 * np.abs(s) ** gamma * np.sign(s), e + dt * (s - a1 * e)
    floor = terminal_floor(e0, de0, np.full(5, a1), np.full(5, a2), gamma, horizon)
    assert floor == pytest.approx(ise, rel=1e-3)


def test_second_order_floor_by_modes() -> None:
    """Against the sum of modes e = a e^(−p₁t) + b e^(−p₂t): a²/(2p₁) + 2ab/(p₁+p₂) + b²/(2p₂)."""
    e0, de0, p1, p2 = 0.7, -1.3, 12.0, 3.0
    b = (de0 + p1 * e0) / (p1 - p2)
    a = e0 - b
    modes = a * a / (2 * p1) + 2 * a * b / (p1 + p2) + b * b / (2 * p2)
    assert second_order_floor(np.array([e0]), np.array([de0]), np.array([p1 + p2]), np.array([p1 * p2])) == (
        pytest.approx(modes))


def test_each_row_floor_matches_its_closed_form(robot: RobotModel) -> None:
    """SMC: Σe₀²/(2α₁); DSMC: the second-order form at (α₁, α₂); computed torque: poles of s² + k_d s + k_p;
    a terminal row (γ = 1.3) with s₀ = 0 never leaves e = e₀e^(−α₁t), so its floor is the first-order one."""
    e0, de0 = np.array([0.5, -0.3, 1.0, 0.2, -0.7]), np.array([0.1, 0.4, -0.5, 0.0, 0.3])
    assert row_floor("sliding_mode", {"law": "static", "alpha1": 4.0}, e0, de0, robot, 20.0) == pytest.approx(
        float(np.sum(e0**2) / 8.0))
    dsmc = {"law": "dynamic", "alpha1": 6.0, "alpha2": 3.0, "gamma": 1.0}
    assert row_floor("sliding_mode", dsmc, e0, de0, robot, 20.0) == pytest.approx(
        second_order_floor(e0, de0, np.full(5, 9.0), np.full(5, 18.0)))
    ct = {"kp": 400.0, "kd": 20.0}  # underdamped, ζ = 0.5: the quadrature of ë + 20ė + 400e = 0
    assert row_floor("computed_torque", ct, e0, de0, robot, 20.0) == pytest.approx(
        _quadrature_floor(e0, de0, 20.0, 400.0), rel=1e-6)
    terminal = {"law": "dynamic", "alpha1": 5.0, "alpha2": 2.5, "gamma": 1.3}
    assert row_floor("sliding_mode", terminal, e0, -5.0 * e0, robot, 20.0) == pytest.approx(
        first_order_floor(e0, np.full(5, 5.0)), rel=1e-6)


def _quadrature_floor(e0: FloatArray, de0: FloatArray, c1: float, c0: float) -> float:
    """∫₀^∞ eᵀe dt of ë + c₁ė + c₀e = 0 by numerical integration (scipy's LSODA)."""
    from scipy.integrate import solve_ivp

    def rhs(_t: float, x: FloatArray) -> FloatArray:
        e, de = x[:5], x[5:10]
        return np.concatenate([de, -c1 * de - c0 * e, [np.dot(e, e)]])

    sol = solve_ivp(rhs, (0.0, 10.0), np.concatenate([e0, de0, [0.0]]), method="LSODA", rtol=1e-11, atol=1e-13)
    return float(sol.y[-1, -1])


@pytest.mark.parametrize("kind,params", [
    ("sliding_mode", {"law": "static", "alpha1": 1.5, "k1": 1.0, "k2": 1.0}),
    ("sliding_mode", {"law": "dynamic", "alpha1": 1.5, "alpha2": 0.75, "gamma": 1.3, "k1": 1.0, "k2": 1.0}),
    ("computed_torque", {"kp": 400.0, "kd": 40.0}),
])
def test_bandwidth_design_puts_every_row_on_the_same_floor(robot: RobotModel, kind: str,
                                                           params: dict[str, object]) -> None:
    e0, de0 = np.array([0.6, -0.9, 0.9, -0.6, 0.6]), np.array([-0.8, -0.3, 0.3, 0.8, 0.8])
    placed, target = bandwidth_overrides(kind, params, e0, de0, robot, 10.0, 20.0)
    assert target == pytest.approx(first_order_floor(e0, np.full(5, 2 * math.pi * 10.0)))
    assert row_floor(kind, placed, e0, de0, robot, 20.0) == pytest.approx(target, rel=1e-6)


@pytest.mark.parametrize("k", [0.5, 1.0, 3.0, 30.0])
def test_bandwidth_scaling_keeps_the_learned_disturbance_loop_damped(robot: RobotModel, k: float) -> None:
    """The learned disturbance's loop s² + λs + Γ (docs/controllers.md) keeps its damping λ/(2√Γ) and its
    leakage-to-pole ratio when the time axis is k times faster, also where the reaching pole is capped."""
    elm = {"k1_min": 1.0, "k1_max": 2.0, "k2_min": 1.0, "k2_max": 2.0, "disturbance_rate": 1e4,
           "disturbance_leakage": 2.0}
    params = {"law": "dynamic", "alpha1": 20.0, "alpha2": 10.0, "gamma": 1.3, "k1": 1.0, "k2": 1.0,
              "reach_pole": 150.0, "gains": "elm", "elm": elm}
    out = scaled_params("sliding_mode", params, k, robot)
    pole = out["reach_pole"][0]
    assert pole <= 150.0 * k * (1 + 1e-12) and (k <= 1.0 or pole < 150.0 * k)  # capped at 30×
    assert pole / (2 * math.sqrt(out["elm"]["disturbance_rate"])) == pytest.approx(150.0 / (2 * math.sqrt(1e4)))
    assert out["elm"]["disturbance_leakage"] / pole == pytest.approx(2.0 / 150.0)
