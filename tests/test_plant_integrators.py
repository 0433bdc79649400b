"""The plant's implicit-friction integrator against today's (explicit friction at 5 kHz): the same scheme
without friction, first-order energy and trajectory errors, and a trajectory bound derived from today's own
error.

Both are semi-implicit Euler, first order: an error e(h) ≈ C h. Today's error constant is estimated from
its own step halving (Richardson: e(h₅) ≈ 2 |q(h₅) − q(h₅ / 2)|), and the implicit scheme at a step h must
stay within the first-order prediction C (h + h₅) of today's trajectory, with a factor 2 for the other
error constant of its friction term (it is implicit there)."""

from __future__ import annotations

import numpy as np
from test_plant import Q_TEST, energy_deviation

from drivers.sim_backend.build import make_plant
from exort.model import RobotModel
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate


def test_without_friction_implicit_friction_is_todays_scheme(robot: RobotModel) -> None:
    # D = ∂f/∂q̇ = 0, so (M + h D) Δ = h (τ − h(q, q̇)) is M Δ = h (τ − h): ABA's step, up to rounding
    plants = [make_plant(robot, rate_hz=5000.0, friction=False, integrator=i)
              for i in ("explicit_friction", "implicit_friction")]
    for p in plants:
        p.reset(Q_TEST, np.full(5, 0.3))
        p.set_brakes(False)
        p.step(np.array([1.0, -2.0, 0.5, 0.3, 0.1]), 1e-3)
    np.testing.assert_allclose(plants[1].q, plants[0].q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plants[1].dq, plants[0].dq, rtol=0, atol=1e-10)


def test_implicit_friction_energy_error_is_first_order_and_todays_scaled_by_the_step(robot: RobotModel) -> None:
    dev_1k = energy_deviation(robot, 1000.0, 5.0, integrator="implicit_friction")
    dev_2k = energy_deviation(robot, 2000.0, 5.0, integrator="implicit_friction")
    today = energy_deviation(robot, 5000.0, 5.0, integrator="explicit_friction")
    assert 1.5 < dev_1k / dev_2k < 2.6  # first order: halving the step halves the bounded error
    assert dev_1k <= 1.3 * (5000.0 / 1000.0) * today  # today's error, scaled linearly to the longer step


def _trajectory(robot: RobotModel, integrator: str, rate_hz: float) -> np.ndarray:
    sc = load_scenario("paper_s1").replace(duration=2.0, plant_rate_hz=rate_hz, plant_integrator=integrator)
    return simulate(sc, "pd_gravity", robot).q


def test_implicit_friction_stays_within_the_first_order_bound_of_todays_trajectory(robot: RobotModel) -> None:
    today, today_half = _trajectory(robot, "explicit_friction", 5000.0), _trajectory(robot, "explicit_friction", 1e4)
    c_today = 2.0 * np.abs(today - today_half).max() * 5000.0  # C of e(h) ≈ C h [rad/s]
    for rate in (1000.0, 2000.0):
        q = _trajectory(robot, "implicit_friction", rate)
        assert np.abs(q - today).max() <= 2.0 * c_today * (1.0 / rate + 1.0 / 5000.0)
    # first order: the differences to a 4 kHz run shrink as (h − h₄)
    fine = _trajectory(robot, "implicit_friction", 4000.0)
    d1, d2 = (np.abs(_trajectory(robot, "implicit_friction", r) - fine).max() for r in (1000.0, 2000.0))
    assert 2.0 < d1 / d2 < 4.5  # (1 − 1/4) / (1/2 − 1/4) = 3 for a first-order method
