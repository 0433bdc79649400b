"""asmc_fnn: the fuzzy layer, the adaptation sign and bounds, and that learning the uncertainty helps."""

from __future__ import annotations

import numpy as np

from exort.controllers import make_controller
from exort.controllers.fnn import AsmcFnn
from exort.model import RobotModel
from exort.research.scenario import Sinusoid, load_scenario
from exort.research.simulate import simulate
from exort.trajectory.reference import Reference
from hal.types import JointState


def _ctl(robot: RobotModel, **overrides: object) -> AsmcFnn:
    ctl = make_controller("asmc_fnn", robot, dict(overrides))
    assert isinstance(ctl, AsmcFnn)
    return ctl


def test_firing_strengths_are_a_partition_of_unity(robot: RobotModel) -> None:
    ctl = _ctl(robot)
    rng = np.random.default_rng(1)
    for _ in range(20):
        e, de = rng.normal(0, 2, (2, robot.n))
        xi = ctl.firing(e, de)
        assert xi.shape == (robot.n, 9)
        assert np.all(xi >= 0) and np.allclose(xi.sum(axis=1), 1.0)
    xi0 = ctl.firing(np.zeros(robot.n), np.zeros(robot.n))
    assert np.all(np.argmax(xi0, axis=1) == 4)  # the (zero, zero) rule fires most at zero error


def test_consequents_adapt_along_s_and_stay_bounded(robot: RobotModel) -> None:
    """θ̇ = Γ ξ s: a persistent s > 0 (the plant lags, d > 0) raises f̂ until the projection bound."""
    ctl = _ctl(robot, leakage=0.0)
    ref = Reference.hold(np.zeros(robot.n))
    state = JointState.zeros(robot.n)
    state.q = np.full(robot.n, 0.2)  # e > 0, ė = 0: s = α₁ e > 0
    ctl.reset(state, ref)
    f_prev = np.zeros(robot.n)
    for k in range(2000):
        ctl.update(k * 1e-3, state, ref, 1e-3)
        f_hat = ctl.diagnostics()["f_hat"]
        assert np.all(f_hat >= f_prev - 1e-12)
        f_prev = f_hat
    assert np.all(f_prev > 0)
    assert np.all(np.abs(ctl.theta) <= ctl.theta_max[:, None] + 1e-12)
    for _ in range(100000 // 1000):  # long enough to hit the bound on the slow joints
        for k in range(1000):
            ctl.update(k * 1e-3, state, ref, 1e-2)
    assert np.all(np.abs(ctl.theta) <= ctl.theta_max[:, None] + 1e-12)


def test_learning_a_constant_disturbance_lowers_the_steady_error(robot: RobotModel) -> None:
    """Nominal plant plus a constant joint torque: the boundary-layer law alone leaves an offset of the
    order d/(k_s + k_r/φ); the FNN learns d and removes most of it."""
    sc = load_scenario("paper_s1")
    n = robot.n
    # 4 rad/s² of unmodelled acceleration on every joint (torque = 4 · M_ii at q = 0), alternating signs
    push_torque = 4.0 * np.diag(robot.mass_matrix(np.zeros(n))) * np.array([1, -1, 1, -1, 1])
    push = Sinusoid(push_torque, 0.0, np.full(n, np.pi / 2), np.zeros(n))
    sc = sc.replace(duration=6.0, disturbance=push, disturbance_start=0.0)
    weak = {"k_s": 2.0, "k_r": 9.5}  # weak fixed feedback, so the offset to remove is clear
    learned = simulate(sc, _ctl(robot, gamma_w=50.0, **weak), robot)
    fixed = simulate(sc, _ctl(robot, gamma_w=0.0, **weak), robot)
    late = learned.t >= 4.0
    e_learned = np.abs(learned.e[late]).mean(axis=0)
    e_fixed = np.abs(fixed.e[late]).mean(axis=0)
    assert not learned.diverged and not fixed.diverged
    assert e_learned.sum() < 0.5 * e_fixed.sum()
