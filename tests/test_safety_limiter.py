"""The command limiter and the limits: the written torque never exceeds the torque or rate limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exort.model import RobotModel
from hal.errors import ConfigError
from safety.limiter import CommandLimiter
from safety.limits import Check, JointLimits, LimitSet, violation_message

DT = 0.001


def limits_of(robot: RobotModel, thermal_time: float = 2.0) -> LimitSet:
    return LimitSet.from_arrays(
        robot.joint_names, position_limits=robot.position_limits, rom=None, rom_margin=0.0,
        velocity_max=robot.velocity_limit, torque_peak=robot.torque_peak,
        torque_continuous=robot.torque_continuous, thermal_time_at_peak=thermal_time,
        torque_rate_max=robot.torque_rate_limit,
    )


values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.sampled_from([0.0, 1e300, -1e300, np.nan, np.inf]),
)


def assert_within(lim: LimitSet, written: list[tuple[np.ndarray, bool]], ceiling_history: list[np.ndarray]) -> None:
    last = np.zeros(lim.n)
    step = lim.torque_rate_max * DT
    for (values_, brake), ceiling in zip(written, ceiling_history, strict=True):
        if brake:
            assert (values_ == 0).all()
            last = np.zeros(lim.n)
            continue
        assert np.isfinite(values_).all()
        assert (np.abs(values_) <= lim.torque_peak).all()
        assert (np.abs(values_) <= ceiling + 1e-12).all()
        assert (np.abs(values_ - last) <= step * (1 + 1e-12)).all()
        last = values_


@settings(max_examples=60, deadline=None)
@given(seq=st.lists(st.lists(values, min_size=5, max_size=5), min_size=50, max_size=400),
       hold=st.integers(1, 40))
def test_random_requests_never_exceed_the_limits(robot: RobotModel, seq: list[list[float]], hold: int) -> None:
    lim = limits_of(robot, thermal_time=0.05)  # a small i²t budget so fold-back happens too
    limiter = CommandLimiter(lim, DT)
    written, ceilings = [], []
    for row in seq:
        for _ in range(hold):  # steps: each request held for a while
            cmd = limiter.limit(np.array(row))
            written.append((cmd.values.copy(), cmd.brake))
            ceilings.append(limiter.ceiling.copy())
    assert_within(lim, written, ceilings)


def test_nan_is_torque_off_with_brakes_and_then_ramps_from_zero(robot: RobotModel) -> None:
    lim = limits_of(robot)
    limiter = CommandLimiter(lim, DT)
    for _ in range(100):
        limiter.limit(lim.torque_peak * 0.5)
    cmd = limiter.limit(np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    assert cmd.brake and (cmd.values == 0).all()
    cmd = limiter.limit(lim.torque_peak)
    assert not cmd.brake
    np.testing.assert_allclose(cmd.values, lim.torque_rate_max * DT)


def test_thermal_fold_back_to_continuous_and_recovery(robot: RobotModel) -> None:
    lim = limits_of(robot, thermal_time=0.5)
    limiter = CommandLimiter(lim, DT)
    onset_at = None
    for k in range(3000):
        cmd = limiter.limit(lim.torque_peak)
        if limiter.fold_onset and onset_at is None:
            onset_at = k
    assert onset_at is not None
    # i²t: (peak² − cont²)·t ≥ budget happens after about thermal_time at peak (plus the ramp-up)
    assert 0.5 <= onset_at * DT <= 0.5 + float(np.max(lim.torque_peak / lim.torque_rate_max)) + 0.01
    np.testing.assert_allclose(cmd.values, lim.torque_continuous)
    for _ in range(5000):  # at zero torque it cools below half the budget and the ceiling comes back
        limiter.limit(np.zeros(lim.n))
    assert not limiter.folded.any()
    np.testing.assert_allclose(limiter.ceiling, lim.torque_peak)


def test_joint_limits_are_validated_with_the_joint_named() -> None:
    base = dict(position_min=-1.0, position_max=1.0, rom_min=-0.5, rom_max=0.5, rom_margin=0.05,
                velocity_max=3.0, torque_peak=10.0, torque_continuous=4.0, thermal_time_at_peak=2.0,
                torque_rate_max=100.0)
    JointLimits("elbow", **base)
    with pytest.raises(ConfigError, match=r"elbow.*range of motion \[-1.5, 0.5\]"):
        JointLimits("elbow", **{**base, "rom_min": -1.5})
    with pytest.raises(ConfigError, match=r"elbow.*torque_continuous"):
        JointLimits("elbow", **{**base, "torque_continuous": 12.0})
    j = JointLimits("elbow", **{**base, "rom_max": 0.98})
    assert j.rom_trip_max == 1.0  # the margin never reaches past the mechanics


def test_violation_message_names_joint_value_limit_and_cause() -> None:
    msg = violation_message(Check.ROM, "shoulder_flexion", 1.7321, 1.65)
    assert "shoulder_flexion" in msg and "1.732" in msg and "1.65" in msg and "likely cause" in msg


def test_violation_message_tells_a_value_just_past_its_limit_from_the_limit() -> None:
    """A monitor trips on the first sample past the limit: the two numbers must not print the same."""
    msg = violation_message(Check.ROM, "elbow_flexion", 2.31903, 2.31881)
    assert "position 2.319 rad" in msg and "2.3188 rad" in msg, msg
    assert "1.5 rad" in violation_message(Check.ROM, "elbow_flexion", 1.5, 1.5)  # equal: no extra digits
