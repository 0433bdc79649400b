"""The generalized-momentum observer: its residual is a first-order low-pass of the true interaction
torque at the stated corner (the closed form ṙ = K_O(τ_int − r)), and a model error reads as ĝ − g at rest."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.sim_backend.build import make_plant
from exort.interaction.momentum_observer import MomentumObserver
from exort.model import load_robot

PERIOD = 1e-3


def _run(tau_ext, cycles: int, bandwidth_hz: float, *, plant_robot=None, command=None):
    """Drive the plant at 1 kHz under ``command(t, q)`` (default: the nominal gravity torque plus a slow
    sinusoid) with τ_int = ``tau_ext(t)``; return the times, residuals and true torques at each sample."""
    robot = load_robot()
    plant = make_plant(plant_robot or robot, joint_torque=tau_ext, rate_hz=5000.0)
    q0 = np.array([0.3, 0.4, 0.1, 1.0, 0.2])
    plant.reset(q0, np.zeros(robot.n))
    observer = MomentumObserver(robot, bandwidth_hz)
    observer.reset(plant.q, plant.dq)
    if command is None:
        def command(t, q):
            return robot.gravity(q) + 2.0 * np.sin(2.0 * math.pi * 0.5 * t) * np.array([1, 1, 0.5, 0.5, 0.1])
    times, residuals, truth = [], [], []
    for k in range(cycles):
        t = k * PERIOD
        tau = command(t, plant.q)
        plant.step(tau, PERIOD)
        r = observer.update(plant.q, plant.dq, plant.tau_applied, PERIOD)
        times.append(t + PERIOD)
        residuals.append(r.copy())
        truth.append(np.asarray(tau_ext(t + PERIOD)))
    return np.array(times), np.array(residuals), np.array(truth)


def test_a_constant_interaction_torque_is_found_with_the_first_order_decay():
    tau = np.array([3.0, -2.0, 1.0, 1.5, -0.5])
    bandwidth = 20.0
    t, r, _ = _run(lambda _t: tau, 400, bandwidth)
    k_o = 2 * math.pi * bandwidth
    bound = np.abs(tau) * np.exp(-k_o * t[:, None]) + 0.02 * np.abs(tau) + 1e-3
    assert np.all(np.abs(r - tau) <= bound)


def test_a_sinusoid_is_seen_through_a_low_pass_at_the_stated_corner():
    amp = np.array([2.0, 2.0, 1.0, 1.0, 0.3])
    freq = 10.0
    bandwidth = 10.0
    t, r, truth = _run(lambda s: amp * math.sin(2 * math.pi * freq * s), 1000, bandwidth)
    # the exact discrete first-order low-pass of the true torque, as the observer's closed form says
    a = math.exp(-2 * math.pi * bandwidth * PERIOD)
    expected = np.zeros_like(truth)
    for k in range(1, len(truth)):
        expected[k] = a * expected[k - 1] + (1 - a) * 0.5 * (truth[k] + truth[k - 1])
    late = t > 0.3
    gain = np.std(r[late], axis=0) / np.std(truth[late], axis=0)
    assert np.allclose(gain, 1 / math.sqrt(2), atol=0.05)  # −3 dB at the corner
    assert np.max(np.abs(r[late] - expected[late])) <= 0.05 * np.max(amp)


def test_no_interaction_gives_a_residual_near_zero_while_the_arm_moves():
    _, r, _ = _run(lambda _t: np.zeros(5), 1000, 20.0)
    assert np.max(np.abs(r)) < 0.02


def test_a_mass_error_reads_as_the_gravity_error_at_rest():
    robot = load_robot()
    heavy = robot.perturbed(mass_scale=1.2)
    q0 = np.array([0.3, 0.4, 0.1, 1.0, 0.2])
    hold = heavy.gravity(q0).copy()
    _, r, _ = _run(lambda _t: np.zeros(5), 500, 20.0, plant_robot=heavy, command=lambda _t, _q: hold)
    assert np.allclose(r[-1], robot.gravity(q0) - hold, atol=1e-3)


def test_a_sample_with_no_time_passed_changes_nothing():
    robot = load_robot()
    observer = MomentumObserver(robot, 10.0)
    observer.reset(np.zeros(5), np.zeros(5))
    before = observer.residual.copy()
    assert np.array_equal(observer.update(np.ones(5), np.ones(5), np.ones(5), 0.0), before)


@pytest.mark.parametrize("bandwidth", [0.0, -1.0, math.inf, math.nan])
def test_a_bandwidth_that_is_not_a_positive_number_is_refused(bandwidth):
    with pytest.raises(ValueError, match="bandwidth_hz"):
        MomentumObserver(load_robot(), bandwidth)
