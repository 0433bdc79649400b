"""The practitioners' baselines converge on paper scenario 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from exort.model import RobotModel, load_robot
from exort.research.metrics import tracking_indices
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from hal.errors import ConfigError

ROBOT = load_robot()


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


@pytest.mark.parametrize(("kind", "gains", "key", "message"), [
    ("pd_gravity", "kp: [-400.0, 400.0, 200.0, 200.0, 40.0]\n  kd: 30.0", "params.kp[0]",
     "value -400 (joint shoulder_flexion) must be > 0"),
    ("pd_gravity", "kp: 400.0\n  kd: [30.0, 30.0, 15.0, -15.0, 2.5]", "params.kd[3]",
     "value -15 (joint elbow_flexion) must be >= 0"),
    ("pd_gravity", "kp: 0.0\n  kd: 30.0", "params.kp", "value 0 must be > 0"),
    ("computed_torque", "kp: -400.0\n  kd: 40.0", "params.kp", "value -400 must be > 0"),
    ("computed_torque", "kp: 400.0\n  kd: [40.0, 40.0, 40.0, 40.0, -1.5]", "params.kd[4]",
     "value -1.5 (joint forearm_pronation) must be >= 0"),
])
def test_negative_baseline_gains_are_refused_naming_key_value_and_limit(
        kind: str, gains: str, key: str, message: str, robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from exort.controllers import make_controller
    from hal.errors import ConfigError

    cfg = tmp_path / "gains.yaml"
    cfg.write_text(f"type: {kind}\nparams:\n  {gains}\n")
    with pytest.raises(ConfigError) as exc:
        make_controller(str(cfg), robot)
    assert str(exc.value) == f"{cfg}: {key}: {message}"


@settings(max_examples=300, deadline=None)
@given(m=st.floats(1e-3, 10.0), h=st.floats(1e-4, 1e-2), kp_share=st.floats(0.0, 2.0), kd_share=st.floats(0.0, 2.0))
def test_the_sampled_pd_stability_bounds_are_jurys(m: float, h: float, kp_share: float, kd_share: float) -> None:
    """The closed loop of a PD on an inertia m, sampled with a zero-order hold at h, has its poles inside the
    unit circle exactly when k_d < 2m/h and k_p < 2k_d/h (the bounds the baselines refuse gains by)."""
    kd = kd_share * 2.0 * m / h
    kp = kp_share * 2.0 * kd / h
    a = np.array([[1.0, h], [0.0, 1.0]])
    b = np.array([[h * h / (2.0 * m)], [h / m]])
    radius = max(abs(np.linalg.eigvals(a - b @ np.array([[kp, kd]]))))
    inside = kd_share < 1.0 and kp_share < 1.0 and kp > 0.0
    margin = min(abs(kd_share - 1.0), abs(kp_share - 1.0), kp_share, kd_share)
    if margin > 1e-3:  # near a bound, or with a vanishing gain, the poles sit on the circle to rounding
        assert (radius < 1.0) == inside, (radius, kp, kd)


def test_a_gain_no_sampled_loop_can_hold_is_refused_naming_the_joint_and_the_bound(tmp_path: Path) -> None:
    from exort.controllers import make_controller
    from exort.controllers.base import FASTEST_RATE_HZ
    from exort.loop.scheduler import MAX_RATE_HZ

    assert FASTEST_RATE_HZ == MAX_RATE_HZ
    make_controller("pd_gravity", ROBOT)  # the shipped gains are far inside the bounds
    make_controller("computed_torque", ROBOT)
    for kind, key, value in (("pd_gravity", "kp", 1e300), ("pd_gravity", "kd", 1e6), ("computed_torque", "kd", 1e5)):
        path = tmp_path / f"{kind}.yaml"
        gains = {"kp": [400.0] * 5, "kd": [30.0] * 5}
        gains[key] = [gains[key][0]] * 4 + [value]
        path.write_text(yaml.safe_dump({"type": kind, "params": gains}))
        with pytest.raises(ConfigError, match=rf"params\.{key}: forearm_pronation: .* cannot be stable at any rate "
                                              rf"up to 5000 Hz: it must be < "):
            make_controller(path, ROBOT)
