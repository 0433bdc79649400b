"""Unit conversions of drivers/can_motor/units.py: hand-computed values and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.can_motor.units import (
    INT16_MAX,
    JointScaling,
    UnitTable,
    counts_to_rad,
    cps_to_rad_s,
    nm_to_permille,
    permille_to_nm,
    rad_s_to_cps,
    rad_to_counts,
)

SHOULDER = JointScaling(counts_per_rev=16384, gear_ratio=100, rated_torque=0.25, torque_constant=0.05)


def test_one_joint_turn_is_counts_per_rev_times_gear() -> None:
    s = SHOULDER
    assert rad_to_counts(2 * math.pi, s.rad_per_count, 0.0) == 16384 * 100
    assert counts_to_rad(16384 * 100, s.rad_per_count, 0.0) == pytest.approx(2 * math.pi)
    assert rad_s_to_cps(2 * math.pi, s.rad_per_count) == 16384 * 100  # one joint turn per second


def test_rated_torque_at_the_joint_is_gear_times_motor_rated() -> None:
    s = SHOULDER
    assert s.rated_torque_mnm == 250  # 0x6076 in mN·m
    assert nm_to_permille(25.0, s.nm_per_permille) == 1000  # 100 × 0.25 N·m = 1000 ‰
    assert permille_to_nm(-400, s.nm_per_permille) == pytest.approx(-10.0)
    assert s.rated_current_ma == 5000  # 0.25 N·m / 0.05 N·m/A


def test_direction_and_offset() -> None:
    s = JointScaling(counts_per_rev=4096, gear_ratio=50, direction=-1, zero_offset=0.5, rated_torque=0.1,
                     torque_constant=0.1)
    assert counts_to_rad(0, s.rad_per_count, s.zero_offset) == pytest.approx(0.5)  # offset: angle at count 0
    assert rad_to_counts(0.5 + 2 * math.pi, s.rad_per_count, s.zero_offset) == -4096 * 50  # reversed
    assert nm_to_permille(5.0, s.nm_per_permille) == -1000  # 50 × 0.1 N·m, reversed


def test_saturation_at_the_object_ranges() -> None:
    s = SHOULDER
    assert nm_to_permille(1e9, s.nm_per_permille) == INT16_MAX
    assert nm_to_permille(-1e9, s.nm_per_permille) == -INT16_MAX
    assert rad_to_counts(1e9, s.rad_per_count, 0.0) == 2**31 - 1


def test_invalid_scalings_are_refused() -> None:
    with pytest.raises(ValueError, match="direction"):
        JointScaling(counts_per_rev=1, gear_ratio=1, direction=2)
    with pytest.raises(ValueError, match="gear_ratio"):
        JointScaling(counts_per_rev=1, gear_ratio=0)


scalings = st.builds(
    JointScaling,
    counts_per_rev=st.sampled_from([1024, 4096, 16384, 2**17]),
    gear_ratio=st.floats(1.0, 200.0),
    direction=st.sampled_from([1, -1]),
    zero_offset=st.floats(-3.0, 3.0),
    rated_torque=st.floats(0.01, 5.0),
    torque_constant=st.floats(0.01, 1.0),
)


@given(s=scalings, q=st.floats(-3.2, 3.2), dq=st.floats(-10.0, 10.0), tau=st.floats(-100.0, 100.0))
def test_round_trips_are_within_half_a_quantum(s: JointScaling, q: float, dq: float, tau: float) -> None:
    q_back = counts_to_rad(rad_to_counts(q, s.rad_per_count, s.zero_offset), s.rad_per_count, s.zero_offset)
    assert abs(q_back - q) <= abs(s.rad_per_count) / 2 + 1e-12
    dq_back = cps_to_rad_s(rad_s_to_cps(dq, s.rad_per_count), s.rad_per_count)
    assert abs(dq_back - dq) <= abs(s.rad_per_count) / 2 + 1e-12
    pm = nm_to_permille(tau, s.nm_per_permille)
    if abs(pm) < INT16_MAX:
        assert abs(permille_to_nm(pm, s.nm_per_permille) - tau) <= abs(s.nm_per_permille) / 2 + 1e-12
    # and counts survive the other way exactly
    c = rad_to_counts(q, s.rad_per_count, s.zero_offset)
    assert rad_to_counts(counts_to_rad(c, s.rad_per_count, s.zero_offset), s.rad_per_count, s.zero_offset) == c


def test_unit_table_vectorises_per_joint() -> None:
    other = JointScaling(counts_per_rev=4096, gear_ratio=50, direction=-1, rated_torque=0.08, torque_constant=0.03)
    table = UnitTable.of([SHOULDER, other])
    q = np.array([0.1, -0.2])
    counts = rad_to_counts(q, table.rad_per_count, table.zero_offset)
    assert counts[0] == rad_to_counts(0.1, SHOULDER.rad_per_count, 0.0)
    assert counts[1] == rad_to_counts(-0.2, other.rad_per_count, 0.0)
