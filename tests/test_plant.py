"""Plant physics: energy conservation, the pendulum period, determinism, brakes, saturation, loads."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.plant import Plant
from exort.model import RobotModel

Q_TEST = np.array([0.5, 0.3, 0.2, 1.0, 0.1])


def energy_deviation(robot: RobotModel, rate_hz: float, seconds: float = 10.0, **options: Any) -> float:
    """The largest |E(t) − E(0)| [J] of the frictionless arm falling from ``Q_TEST`` (``options``: the
    plant's, e.g. its ``integrator``)."""
    plant = make_plant(robot, rate_hz=rate_hz, friction=False, **options)
    plant.reset(Q_TEST, np.zeros(5))
    e0 = plant.energy()
    dev = 0.0
    for _ in range(int(seconds * 100)):
        plant.step(np.zeros(5), 0.01)
        dev = max(dev, abs(plant.energy() - e0))
    return dev


def test_energy_is_conserved_without_friction_or_torque(robot: RobotModel) -> None:
    # Tolerance: 0.5 % of the largest potential-energy swing of the arm, m_total · g · reach.
    total_mass = sum(i.mass for i in robot.model.inertias[1:])
    reach = float(np.linalg.norm(robot.hand_position(np.zeros(5))))
    tolerance = 0.005 * total_mass * 9.81 * reach
    dev_5k = energy_deviation(robot, 5000.0)
    assert dev_5k < tolerance
    # Semi-implicit Euler is first order: halving the step halves the (bounded) energy error.
    dev_10k = energy_deviation(robot, 10000.0, seconds=5.0)
    dev_5k_short = energy_deviation(robot, 5000.0, seconds=5.0)
    assert 1.5 < dev_5k_short / dev_10k < 2.6


def _pendulum(mass: float, length: float, inertia_c: float, armature: float) -> pin.Model:
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(j, pin.Inertia(mass, np.array([0.0, 0.0, -length]), np.eye(3) * inertia_c),
                            pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.armature = np.array([armature])
    return model


def test_pendulum_small_angle_period() -> None:
    m, length, ic, arm = 1.5, 0.4, 0.002, 0.01
    model = _pendulum(m, length, ic, arm)
    plant = Plant(model, viscous=np.zeros(1), coulomb=np.zeros(1), torque_limit=np.ones(1),
                  hand_frame_id=model.getFrameId("tip"))
    plant.reset(np.array([0.01]), np.zeros(1))
    expected = 2 * math.pi * math.sqrt((m * length**2 + ic + arm) / (m * 9.81 * length))
    crossings = []
    prev = plant.q[0]
    while len(crossings) < 5:
        plant.step(np.zeros(1), 0.0002)
        if prev > 0 >= plant.q[0]:  # downward zero crossing, interpolated
            frac = prev / (prev - plant.q[0])
            crossings.append(plant.t - (1 - frac) * plant.h)
        prev = plant.q[0]
    period = float(np.mean(np.diff(crossings)))
    assert abs(period - expected) / expected < 1e-3


def test_perturbed_gravity_scales_as_derived(robot: RobotModel) -> None:
    g = robot.gravity(Q_TEST)
    lam, mu = 1.2, 1.3
    assert np.allclose(robot.perturbed(length_scale=lam, mass_scale=mu).gravity(Q_TEST), lam * mu * g,
                       rtol=1e-12, atol=1e-12)
    # A payload m_p at the hand adds J_handᵀ · (−m_p · g_vec) … the torque that holds m_p against gravity.
    m_p = 0.8
    heavy = robot.perturbed(payload=m_p)
    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, Q_TEST, robot.hand_frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    expected = g - J.T @ (m_p * robot.model.gravity.linear)
    assert np.allclose(heavy.gravity(Q_TEST), expected, atol=1e-10)


def test_same_inputs_give_bit_identical_trajectories(robot: RobotModel) -> None:
    def run() -> np.ndarray:
        plant = make_plant(robot, noise_q=1e-3, noise_dq=1e-2, encoder_resolution=1e-4, seed=7,
                           joint_torque=lambda t: np.full(5, math.sin(3 * t)))
        plant.reset(Q_TEST, np.zeros(5))
        out = []
        for k in range(300):
            q, dq = plant.measure()
            plant.step(-5.0 * (q - Q_TEST) - 0.5 * dq + 0.01 * k, 0.001)
            out.append(np.concatenate([q, dq, plant.q]))
        return np.array(out)

    a, b = run(), run()
    assert a.tobytes() == b.tobytes()


def test_brakes_lock_joints_and_free_joints_still_move(robot: RobotModel) -> None:
    plant = make_plant(robot)
    plant.reset(Q_TEST, np.zeros(5))
    plant.set_brakes(np.array([True, True, True, False, False]))
    plant.step(np.zeros(5), 0.2)
    assert np.array_equal(plant.q[:3], Q_TEST[:3])
    assert np.abs(plant.q[3:] - Q_TEST[3:]).max() > 1e-3  # the elbow falls under gravity
    # Fully braked: the holding torque equals gravity at rest.
    plant.set_brakes(True)
    plant.step(np.zeros(5), 0.01)
    assert np.allclose(plant.brake_load, robot.gravity(plant.q), atol=1e-9)


def test_actuator_saturation_clips_the_command(robot: RobotModel) -> None:
    plant = make_plant(robot)
    plant.step(np.full(5, 1e6), 0.001)
    assert np.array_equal(plant.tau_applied, robot.torque_peak)


def test_hand_force_maps_through_the_jacobian_by_virtual_work(robot: RobotModel) -> None:
    force = np.array([3.0, -2.0, 5.0])
    plant = make_plant(robot, hand_force=lambda t: force)
    tau = plant.external_torque(0.0, Q_TEST)
    eps = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = eps
        dp = robot.hand_position(Q_TEST + dq) - robot.hand_position(Q_TEST - dq)
        assert math.isclose(tau[i], force @ dp / (2 * eps), rel_tol=1e-6, abs_tol=1e-8)


def test_a_released_brake_holds_no_load(robot: RobotModel) -> None:
    """``brake_load`` is the torque the engaged brakes hold: zero on every joint whose brake is released,
    including right after a release (not the last braked step's holding torques)."""
    plant = make_plant(robot)
    plant.reset(Q_TEST, np.zeros(5))
    plant.set_brakes(True)
    plant.step(np.zeros(5), 0.01)
    assert np.all(plant.brake_load[:4] != 0.0)  # gravity loads the braked shoulder and elbow
    partial = np.array([True, False, True, False, False])
    plant.set_brakes(partial)
    plant.step(np.zeros(5), 0.01)
    assert np.all(plant.brake_load[~partial] == 0.0)
    plant.set_brakes(False)
    assert np.all(plant.brake_load == 0.0)
    plant.step(np.zeros(5), 0.01)
    assert np.all(plant.brake_load == 0.0)


def test_a_free_step_is_semi_implicit_euler_on_aba_sub_step_by_sub_step(robot: RobotModel) -> None:
    """The compiled sub-step (``substep.euler_friction``) computes the model's expressions in their order,
    bit for bit: friction with the C library's tanh, external torque at the sub-step's start, ABA, then
    q̇ ← q̇ + h q̈ and q ← q + h q̇, in the plant's own arrays (rewritten in place: no allocation per step)."""
    def ext(t: float) -> np.ndarray:
        return np.full(5, math.sin(40.0 * t))

    plant = make_plant(robot, joint_torque=ext)
    plant.reset(Q_TEST, np.array([0.0031, -0.0047, 0.0012, -0.0093, 0.0066]))  # in the Coulomb smoothing band
    plant.set_brakes(False)
    q, dq = plant.q.copy(), plant.dq.copy()
    held_q, held_dq = plant.q, plant.dq
    tau = np.array([1.0, -2.0, 0.5, 300.0, -0.1])  # joint 3 beyond its peak: saturated
    tau_motor = np.clip(tau, -robot.torque_peak, robot.torque_peak)
    h = plant.h
    tanh = np.vectorize(math.tanh)
    for i in range(7):
        tau_i = tau_motor - plant.viscous * dq - plant.coulomb * tanh(dq * (1.0 / plant.coulomb_velocity))
        tau_i = tau_i + ext(i * h)
        ddq = pin.aba(plant.model, plant.model.createData(), q, dq, tau_i)
        dq = dq + h * ddq
        q = q + h * dq
    plant.step(tau, 7 * h)
    assert plant.ticks == 7
    assert plant.q.tobytes() == q.tobytes() and plant.dq.tobytes() == dq.tobytes()
    assert held_q is plant.q and held_dq is plant.dq
