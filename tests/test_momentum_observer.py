"""The generalized-momentum observer: its residual is a first-order low-pass of the true interaction
torque at the stated corner (the closed form ṙ = K_O(τ_int − r)), a model error reads as ĝ − g at rest, and
its one-RNEA quadrature agrees with the momentum form's trapezoid over Δp and Cᵀq̇ − g."""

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


def _trapezoid_residuals(robot, qs, dqs, taus, bandwidth_hz):
    """The residual by the momentum form itself: Δp/h − τ + the trapezoid of f − Cᵀq̇ + g (p = M q̇)."""
    import pinocchio as pin

    data = robot.model.createData()
    a = math.exp(-2 * math.pi * bandwidth_hz * PERIOD)

    def p_and_terms(q, dq):
        m = pin.crba(robot.model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        coriolis = pin.computeCoriolisMatrix(robot.model, data, q, dq)
        friction = robot.viscous_friction * dq + robot.coulomb_friction * np.tanh(dq / robot.coulomb_velocity)
        return m @ dq, friction - coriolis.T @ dq + pin.computeGeneralizedGravity(robot.model, data, q)

    r = np.zeros(robot.n)
    p, terms = p_and_terms(qs[0], dqs[0])
    out = []
    for q, dq, tau in zip(qs[1:], dqs[1:], taus[1:], strict=True):
        p_new, terms_new = p_and_terms(q, dq)
        r = a * r + (1 - a) * ((p_new - p) / PERIOD - tau + 0.5 * (terms + terms_new))
        p, terms = p_new, terms_new
        out.append(r.copy())
    return np.array(out)


def test_the_midpoint_rnea_quadrature_matches_the_momentum_trapezoid():
    robot = load_robot()
    plant = make_plant(robot, joint_torque=lambda t: np.array([2.0, 2.0, 1.0, 1.0, 0.3]) * math.sin(20 * math.pi * t),
                       rate_hz=5000.0)
    plant.reset(np.array([0.3, 0.4, 0.1, 1.0, 0.2]), np.zeros(robot.n))
    observer = MomentumObserver(robot, 20.0)
    observer.reset(plant.q, plant.dq)
    qs, dqs, taus, residuals = [plant.q.copy()], [plant.dq.copy()], [plant.tau_applied.copy()], []
    for k in range(1000):
        plant.step(robot.gravity(plant.q) + 2.0 * math.sin(math.pi * k * PERIOD) * np.ones(robot.n), PERIOD)
        residuals.append(observer.update(plant.q, plant.dq, plant.tau_applied, PERIOD).copy())
        qs.append(plant.q.copy())
        dqs.append(plant.dq.copy())
        taus.append(plant.tau_applied.copy())
    reference = _trapezoid_residuals(robot, qs, dqs, taus, 20.0)
    peak = np.max(np.abs(reference))
    assert peak > 1.0  # the arm moved and was pushed
    # both are second-order quadratures of the same integral: an order below the 5 % the low-pass test allows
    assert np.max(np.abs(np.array(residuals) - reference)) <= 0.01 * peak


def test_a_joint_torque_sensor_reading_needs_no_friction_model():
    """A link-side joint torque sensor on the elbow reads τ_s = τ − f(q̇): the joint's friction is behind it.
    Fed τ_s there, the observer without the elbow's friction model finds τ_int as well as the motor-torque
    observer with it; keeping the friction model counts the friction twice, an error of f(q̇)."""
    robot = load_robot()
    elbow = 3
    tau_ext = np.array([1.0, -1.0, 0.5, 1.5, 0.2])
    plant = make_plant(robot, joint_torque=lambda _t: tau_ext, rate_hz=5000.0)
    plant.reset(np.array([0.3, 0.4, 0.1, 1.0, 0.2]), np.zeros(robot.n))
    mask = [True] * robot.n
    mask[elbow] = False
    motor, sensor, twice = (MomentumObserver(robot, 20.0), MomentumObserver(robot, 20.0, friction=mask),
                            MomentumObserver(robot, 20.0))
    for obs in (motor, sensor, twice):
        obs.reset(plant.q, plant.dq)
    errors: dict[str, list[float]] = {"motor": [], "sensor": [], "twice": []}
    friction = []
    for k in range(3000):
        t = k * PERIOD
        plant.step(robot.gravity(plant.q) + 3.0 * np.sin(2.0 * math.pi * 0.7 * t) * np.array([0, 0, 0, 1, 0]), PERIOD)
        reading = plant.tau_applied.copy()
        reading[elbow] -= robot.friction(plant.dq)[elbow]
        for name, obs, tau in (("motor", motor, plant.tau_applied), ("sensor", sensor, reading),
                               ("twice", twice, reading)):
            errors[name].append(float(obs.update(plant.q, plant.dq, tau, PERIOD)[elbow] - tau_ext[elbow]))
        friction.append(float(robot.friction(plant.dq)[elbow]))
    rms = {k: float(np.sqrt(np.mean(np.square(v[500:])))) for k, v in errors.items()}
    f_rms = float(np.sqrt(np.mean(np.square(friction[500:]))))
    assert f_rms > 0.1  # the elbow moved: there is friction to count
    assert rms["sensor"] <= 1.2 * rms["motor"] + 0.01, rms
    assert rms["twice"] >= 0.8 * f_rms, (rms, f_rms)
