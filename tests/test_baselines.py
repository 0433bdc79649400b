"""The practitioners' baselines converge on paper scenario 1."""

from __future__ import annotations

import numpy as np
import pytest

from exort.metrics import tracking_indices
from exort.model import RobotModel
from exort.scenario import load_scenario
from exort.simulate import simulate


@pytest.fixture(scope="module")
def s1_short():  # type: ignore[no-untyped-def]
    return load_scenario("paper_s1").replace(duration=8.0)


def test_computed_torque_with_an_exact_model_reaches_sub_milliradian_error(s1_short, robot: RobotModel) -> None:  # type: ignore[no-untyped-def]
    r = simulate(s1_short, "computed_torque", robot)
    assert not r.diverged
    # ë + 40ė + 400e = 0: the 1 rad initial error decays as (1 + 20t)e^{-20t}, below 1e-6 rad after 1 s;
    # what remains is the zero-order hold's discretisation error.
    final = np.abs(r.e[r.t >= 6.0]).max()
    assert final < 1e-3


def test_pd_gravity_converges_to_a_bounded_error(s1_short, robot: RobotModel) -> None:  # type: ignore[no-untyped-def]
    r = simulate(s1_short, "pd_gravity", robot)
    assert not r.diverged
    e = np.abs(r.e)
    assert e[0].max() > 0.5  # starts far off (q0 = 0, q_d(0) = sin(phase))
    # Steady state of PD+g on a moving reference: |e| ~ (M q̈_d + C q̇_d + friction) / K_p, well under 0.05 rad.
    assert e[r.t >= 5.0].max() < 0.05
    idx = tracking_indices(r.t, r.q, r.q_d, r.tau)
    assert idx["SETTLING"] < 5.0  # within 0.01 rad for good, early
