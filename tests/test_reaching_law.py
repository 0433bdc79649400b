"""The actuator-aware reaching law of the dynamic family: the torque-rate bound for any state (huge σ
included), the integral-like action under a step load and anti-windup under saturation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.sim_backend.build import make_plant
from exort.controllers import make_controller
from exort.controllers.sliding_mode import SlidingMode
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState

FOREARM = 4


def _law(robot: RobotModel, *, gains: float, exponential: bool, bounded: bool = True) -> SlidingMode:
    """A DTSMC at the shipped surface with reaching gains ``gains`` (0: no reaching term)."""
    k3 = np.full(robot.n, 1.9) if exponential else None
    return SlidingMode(robot, "law", dynamic=True, alpha1=np.full(robot.n, 20.0), alpha2=np.full(robot.n, 10.0),
                       gamma=1.3, k1=np.full(robot.n, gains), k2=np.full(robot.n, gains), k3=k3, sigma_cap=30.0,
                       reach_pole=np.full(robot.n, 60.0) if bounded else None,
                       reach_share=0.5 if bounded else None)


def _state(q: FloatArray, dq: FloatArray, stamp: int) -> JointState:
    s = JointState.zeros(q.size)
    s.q, s.dq, s.stamp_ns = q.copy(), dq.copy(), stamp
    return s


def _u_dot(ctl: SlidingMode, q: FloatArray, dq0: FloatArray, dq1: FloatArray, ref: Reference) -> FloatArray:
    """u̇ [N·m/s] of one step from a reset at (q, q̇₀) to the measurement (q, q̇₁) 1 ms later: the velocity
    jump puts |ë|, and so |σ|, near |q̇₁ − q̇₀|/1 ms (up to 10⁶ rad/s²)."""
    ctl.reset(_state(q, dq0, 0), ref)
    ctl.update(0.001, _state(q, dq1, 1), ref, 0.001)
    return ctl.diagnostics()["u_dot"]


vectors = st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5).map(np.array)


@settings(max_examples=60, deadline=None)
@given(q=vectors, dq0=vectors, jump=vectors, scale=st.sampled_from([1e-3, 1.0, 30.0, 1e3]))
def test_reaching_term_takes_at_most_its_torque_rate_budget(robot: RobotModel, q: FloatArray, dq0: FloatArray,
                                                            jump: FloatArray, scale: float) -> None:
    """|u̇ − u̇(no reaching term)|_j ≤ Σ_k |M_jk| · share · R_k / M_kk (docs/controllers.md), whatever σ:
    the exponential term and the switching gains never push u̇ further than their share of the rate limit."""
    ref = Reference(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5))
    law, free = _law(robot, gains=500.0, exponential=True), _law(robot, gains=0.0, exponential=False)
    dq1 = dq0 + scale * jump
    u_dot, u_dot_free = _u_dot(law, q, dq0, dq1, ref), _u_dot(free, q, dq0, dq1, ref)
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
