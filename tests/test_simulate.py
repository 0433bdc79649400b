"""The lockstep research loop (``exort.research.simulate``): what counts as a diverged run."""

from __future__ import annotations

import numpy as np

from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.model import RobotModel
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState

FAIL_AT = 50  # cycle


class _FailsAt(Controller):
    """A working law whose output becomes non-finite from cycle ``FAIL_AT`` on (a law that blew up)."""

    def __init__(self, inner: Controller, bad: float) -> None:
        self.inner, self.bad, self.name, self.cycle = inner, bad, "fails", 0

    def reset(self, state: JointState, ref: Reference) -> None:
        self.inner.reset(state, ref)
        self.cycle = 0

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        tau = self.inner.update(t, state, ref, dt)
        self.cycle += 1
        return np.full_like(tau, self.bad) if self.cycle > FAIL_AT else tau

    def diagnostics(self) -> dict[str, FloatArray]:
        return self.inner.diagnostics()


def test_a_non_finite_command_is_a_divergence_not_a_braked_arm(robot: RobotModel) -> None:
    """A law that returns NaN or inf has failed: the run is diverged and ends there, so its indices are not
    scored (with the arm frozen by torque off its error would stay below the divergence bound)."""
    sc = load_scenario("paper_s1").replace(duration=0.5)
    for bad in (np.nan, np.inf):
        r = simulate(sc, _FailsAt(make_controller("computed_torque", robot), bad), robot)
        assert r.diverged
        assert len(r.t) == FAIL_AT and np.all(np.isfinite(r.tau))


def test_a_scenario_starts_at_its_initial_velocity(robot: RobotModel) -> None:
    """paper_s2 starts at q̇(0) = [-0.8, -0.8, 2, 2, -0.2] rad/s: the first measured state has it (brakes
    engaged at configure() must not zero it)."""
    sc = load_scenario("paper_s2")
    assert np.abs(sc.dq0).max() > 0
    r = simulate(sc.replace(duration=0.01), "pd_gravity", robot)
    assert np.array_equal(r.dq[0], sc.dq0) and np.array_equal(r.q[0], sc.q0)
