"""A value that would disable a monitor is refused: every safety threshold has a range (docs/safety.md,
"Threshold ranges"), some derived from the robot or the control rate, and a value outside it is refused with
one line naming the file, the key (and the joint where the range is a joint's), the value and the range.
Rates must be ones the scheduler holds: a whole number of microseconds per period (within 1 ppm), in
[1, 5000] Hz.
"""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exort.assembly.safety_config import build_supervisor, load_safety
from exort.cli import main
from exort.loop.scheduler import SchedulerConfig, rate_problem
from exort.model import RobotModel
from hal.errors import ConfigError

#: (section, key, lowest, highest) of the ranges that are fixed numbers
FIXED = [
    ("limits", "rom_margin", 0.0, 0.2),
    ("limits", "patient_velocity_factor", 1.0, 3.0),
    ("limits", "thermal_time_at_peak", 0.1, 30.0),
    ("monitors", "rom_outward_velocity", 0.0, 0.2),
    ("monitors", "saturation_time", 0.0, 2.0),  # up to the default thermal_time_at_peak
    ("monitors", "torque_rate_jump_factor", 1.0, 10.0),
    ("monitors", "frozen_velocity", 0.0, 0.5),
]
COUNTS = [("monitors", "stale_cycles", 1, 100), ("monitors", "overrun_streak", 1, 100)]


def _config(text: str) -> Path:
    directory = Path(tempfile.mkdtemp(prefix="exort-safety-"))
    path = directory / "safety.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _one_line(exc: ConfigError, path: Path, key: str) -> str:
    message = str(exc)
    assert "\n" not in message and message.startswith(f"{path}: {key}: "), message
    return message


@settings(max_examples=80, deadline=None)
@given(case=st.sampled_from(FIXED), value=st.floats(-10.0, 1e7, allow_nan=False))
def test_a_threshold_outside_its_range_is_refused(case: tuple[str, str, float, float], value: float) -> None:
    section, key, lo, hi = case
    # a time at peak below the default saturation time is refused for the saturation time (the test below)
    other = "monitors:\n  saturation_time: 0.0\n" if key == "thermal_time_at_peak" else ""
    path = _config(f"{section}:\n  {key}: {value!r}\n{other}")
    if lo <= value <= hi:
        load_safety(path)
        return
    with pytest.raises(ConfigError) as err:
        load_safety(path)
    message = _one_line(err.value, path, f"{section}.{key}")
    assert f"is outside [{lo}, {hi}]" in message and repr(value) in message, message


@settings(max_examples=40, deadline=None)
@given(case=st.sampled_from(COUNTS), value=st.integers(-5, 10**6))
def test_a_count_outside_its_range_is_refused(case: tuple[str, str, int, int], value: int) -> None:
    section, key, lo, hi = case
    path = _config(f"{section}:\n  {key}: {value}\n")
    if lo <= value <= hi:
        load_safety(path)
        return
    with pytest.raises(ConfigError, match=re.escape(f"{section}.{key}: value {value} is outside [{lo}, {hi}]")):
        load_safety(path)


@settings(max_examples=40, deadline=None)
@given(thermal=st.floats(0.1, 30.0), saturation=st.floats(0.0, 40.0))
def test_a_saturation_longer_than_the_time_at_peak_is_refused(thermal: float, saturation: float) -> None:
    path = _config(f"limits:\n  thermal_time_at_peak: {thermal!r}\nmonitors:\n  saturation_time: {saturation!r}\n")
    if saturation <= thermal:
        assert load_safety(path).supervisor.monitors.saturation_time == saturation
        return
    with pytest.raises(ConfigError) as err:
        load_safety(path)
    assert f"is outside [0.0, {thermal}]" in _one_line(err.value, path, "monitors.saturation_time")


@settings(max_examples=40, deadline=None)
@given(bound=st.floats(0.01, 1e7))
def test_a_tracking_error_bound_beyond_half_a_joints_range_is_refused(robot: RobotModel, bound: float) -> None:
    path = _config(f"monitors:\n  tracking_error: {bound!r}\n")
    span = robot.position_limits[:, 1] - robot.position_limits[:, 0]
    narrowest = int(span.argmin())
    cfg = load_safety(path)
    if bound <= 0.5 * span[narrowest]:
        build_supervisor(cfg, robot, 0.001)
        return
    with pytest.raises(ConfigError) as err:
        build_supervisor(cfg, robot, 0.001)
    message = _one_line(err.value, path, "monitors.tracking_error")
    assert message.endswith(f"{robot.joint_names[narrowest]}: {bound:g} rad is outside [0.01, "
                            f"{0.5 * span[narrowest]:.4g}] rad, half the joint's mechanical range "
                            f"({span[narrowest]:.4g} rad): the monitor could not trip in time"), message


@settings(max_examples=30, deadline=None)
@given(periods=st.integers(2, 20_000), period_us=st.sampled_from([200, 1000, 2000, 2500, 10_000]))
def test_a_stall_limit_beyond_a_second_is_refused(robot: RobotModel, periods: int, period_us: int) -> None:
    path = _config(f"monitors:\n  stall_periods: {periods}\n")
    cfg = load_safety(path)
    most = 1_000_000 // period_us
    if periods <= most:
        build_supervisor(cfg, robot, period_us * 1e-6)
        return
    with pytest.raises(ConfigError) as err:
        build_supervisor(cfg, robot, period_us * 1e-6)
    assert f"{periods} periods is outside [2, {most}] periods" in _one_line(err.value, path, "monitors.stall_periods")


@settings(max_examples=100, deadline=None)
@given(period_us=st.integers(100, 20_000), fraction=st.sampled_from([0.0, 0.03, 0.25, 0.5, 0.97]))
def test_a_rate_is_held_only_with_a_whole_number_of_microseconds(period_us: int, fraction: float) -> None:
    # periods up to 20 ms: 1 ppm of them is under 0.021 µs, and every fraction here is 0.03 µs or more from a whole one
    rate = 1e6 / (period_us + fraction)
    holds = fraction == 0.0 and period_us >= 200
    assert (rate_problem(rate) is None) == holds, (rate, rate_problem(rate))
    if holds:
        assert SchedulerConfig(rate).period_ns == period_us * 1000
    else:
        with pytest.raises(ValueError, match=r"^rate_hz: "):
            SchedulerConfig(rate)


def test_a_low_rate_is_held_within_a_ppm_of_whole_microseconds() -> None:
    assert rate_problem(3.0) is None  # 333333.33 µs: the drives' 333333 µs is 1 ppm short
    assert rate_problem(1.0) is None and rate_problem(0.999) is not None
    assert rate_problem(7.3) == ("7.3 Hz has a period of 136986.3014 µs, not a whole number of microseconds "
                                 "(e.g. 7.30001606 Hz)")


@pytest.mark.parametrize(("rate", "why"), [
    ("7.3", "7.3 Hz has a period of 136986.3014 µs, not a whole number of microseconds (e.g. 7.30001606 Hz)"),
    (str(1 / 7.3), f"{1 / 7.3:g} Hz is outside [1, 5000] Hz"),
    ("6000", "6000 Hz is outside [1, 5000] Hz"),
    ("3000", "3000 Hz has a period of 333.3333333 µs, not a whole number of microseconds (e.g. 3003.003003 Hz)"),
])
def test_a_rate_the_scheduler_cannot_hold_is_refused_before_the_run(
        rate: str, why: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec"
    assert main(["run", "--fast", "--quiet", "--rerun", "off", "--rate", rate, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"exort run: error: --rate: {why}\n"
    assert not out.exists()


def test_the_shipped_config_is_inside_every_range(robot: RobotModel) -> None:
    cfg = load_safety()
    for rate in (400.0, 500.0, 1000.0):  # the shipped deploy configs' rates
        assert rate_problem(rate) is None
        build_supervisor(cfg, robot, 1.0 / rate)
    assert math.isclose(cfg.supervisor.monitors.stall_periods * 0.001, 0.1)
