"""The practitioners' baselines converge on paper scenario 1."""

from __future__ import annotations

import numpy as np
import pytest

from exort.model import RobotModel
from exort.research.metrics import tracking_indices
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate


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
