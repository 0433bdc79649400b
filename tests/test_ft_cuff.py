"""The F/T cuff sensor's processing (``drivers.ft_cuff``): τ = J_Sᵀ W against virtual work by finite differences
of the sensor frame's pose, the mount's pose against the wrench's change of frame, the null space of J_Sᵀ, the
tare and the low-pass's step response."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.ft_cuff import CuffMount, CuffSensor
from exort.model import load_robot

ROBOT = load_robot()
H = 1e-3  # the control period [s]


def poses() -> st.SearchStrategy[np.ndarray]:
    lim = ROBOT.position_limits
    return st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in lim]).map(np.array)


def vectors(n: int, bound: float) -> st.SearchStrategy[np.ndarray]:
    return st.lists(st.floats(-bound, bound), min_size=n, max_size=n).map(np.array)


def sensor(mount: CuffMount | None = None, cutoff_hz: float | None = None) -> CuffSensor:
    return CuffSensor(ROBOT.model, mount or CuffMount(), period_s=H, cutoff_hz=cutoff_hz)


def pose(s: CuffSensor, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(s.model, s.data, q)
    return s.data.oMf[s.frame_id].copy()


@settings(max_examples=60, deadline=None)
@given(q=poses(), wrench=vectors(6, 50.0), xyz=vectors(3, 0.1), rpy=vectors(3, math.pi))
def test_the_joint_torque_is_the_virtual_work_of_the_wrench(q: np.ndarray, wrench: np.ndarray, xyz: np.ndarray,
                                                            rpy: np.ndarray) -> None:
    """τ_j = W · δx_j/δq_j: δx_j is the sensor frame's displacement in its own axes (log of the relative pose,
    central differences) when joint j moves; any mount."""
    s = sensor(CuffMount("wrist_cuff", xyz, rpy))
    tau = s.update(wrench, q).copy()
    here, eps = pose(s, q).inverse(), 1e-6
    for j in range(ROBOT.n):
        dq = np.zeros(ROBOT.n)
        dq[j] = eps
        ahead, behind = pin.log6(here * pose(s, q + dq)).vector, pin.log6(here * pose(s, q - dq)).vector
        work = float(wrench @ (ahead - behind)) / (2.0 * eps)
        assert work == pytest.approx(tau[j], abs=1e-6 * (1.0 + np.abs(wrench).sum()))


@settings(max_examples=60, deadline=None)
@given(q=poses(), wrench=vectors(6, 50.0), xyz=vectors(3, 0.1), rpy=vectors(3, math.pi))
def test_a_mounts_pose_changes_the_reading_not_the_joint_torque(q: np.ndarray, wrench: np.ndarray, xyz: np.ndarray,
                                                                rpy: np.ndarray) -> None:
    """One wrench on the cuff, read by a sensor on the cuff frame and by one offset and turned from it (the
    reading changed by the frame change of a force, M⁻¹·W): the same joint torque."""
    offset = CuffMount("wrist_cuff", xyz, rpy)
    there = pin.Force(wrench)  # at the cuff frame, in its axes
    in_offset = offset.placement().actInv(there).vector
    assert np.allclose(sensor(offset).update(in_offset, q), sensor().update(wrench, q), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(q=poses())
def test_a_wrench_in_the_null_space_of_the_jacobians_transpose_makes_no_joint_torque(q: np.ndarray) -> None:
    s = sensor()
    J = s.jacobian(q)
    null = np.linalg.svd(J.T)[2][-1]  # 6 wrench axes, at most 5 joints: at least one
    assert np.allclose(s.update(100.0 * null, q), 0.0, atol=1e-9)


def test_an_upper_arm_cuff_transmits_the_shoulders_torque_only() -> None:
    s = sensor(CuffMount("upper_arm_human", np.array([0.0, 0.0, -0.15]), np.zeros(3)))
    tau = s.update(np.array([10.0, -5.0, 3.0, 1.0, 2.0, -1.0]), np.radians([30.0, 20.0, 10.0, 60.0, 20.0]))
    assert np.any(tau[:3] != 0.0) and np.array_equal(tau[3:], np.zeros(2))


def test_the_tare_removes_a_constant_bias() -> None:
    q = np.radians([20.0, 30.0, 0.0, 45.0, 10.0])
    bias, wrench = np.array([3.0, -2.0, 15.0, 0.4, -0.3, 0.1]), np.array([1.0, 2.0, -4.0, 0.2, 0.0, 0.5])
    s = sensor()
    expected = s.jacobian(q).T @ wrench
    assert not np.allclose(s.update(bias + wrench, q), expected)  # untared: the bias reads as torque
    s.tare(np.tile(bias, (10, 1)))
    assert np.allclose(s.bias, bias, rtol=1e-15)
    assert np.allclose(s.update(bias + wrench, q), expected, atol=1e-12)


@pytest.mark.parametrize("cutoff_hz", [5.0, 20.0, 100.0])
def test_the_low_pass_step_response_follows_its_time_constant(cutoff_hz: float) -> None:
    """After a step, the filtered wrench is 1 − e^(−t/T) of it at t = k·h, T = 1/(2π f_c): 1 − 1/e at t = T."""
    s, step = sensor(cutoff_hz=cutoff_hz), np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    T = 1.0 / (2.0 * math.pi * cutoff_hz)
    q = np.radians([20.0, 30.0, 0.0, 45.0, 10.0])
    k_T = round(T / H)
    for k in range(1, 5 * k_T + 1):
        s.update(step, q)
        assert s.wrench[2] == pytest.approx(10.0 * (1.0 - math.exp(-k * H / T)), rel=1e-9)
        if k == k_T:
            assert s.wrench[2] / 10.0 == pytest.approx(1.0 - math.exp(-1.0), abs=math.exp(-1.0) * H / T)
    assert np.allclose(s.torque, s.jacobian(q).T @ s.wrench)


@pytest.mark.parametrize("cutoff_hz", [0.0, -1.0, 500.0, 2000.0])
def test_a_cutoff_outside_zero_to_nyquist_is_refused(cutoff_hz: float) -> None:
    with pytest.raises(ValueError, match=r"cutoff_hz must be in \(0, 500\) Hz"):
        sensor(cutoff_hz=cutoff_hz)
