"""hal: lifecycle misuse, NaN and shape refusal, command modes, and the driver registry's errors."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import Clock, SimJointInterface
from exort.model import RobotModel, load_robot
from hal import (
    CommandMode,
    DriverNotFoundError,
    JointCommand,
    JointInterface,
    JointStatus,
    Lifecycle,
    LifecycleError,
    WriteStatus,
    get_factory,
    register_driver,
)
from hal.registry import _FACTORIES


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot()


def make_joints(robot: RobotModel, clock: Clock = "lockstep") -> SimJointInterface:
    return SimJointInterface(make_plant(robot), robot.joint_names, period_s=1e-3, clock=clock)


def test_lifecycle_runs_in_order(robot: RobotModel) -> None:
    j = make_joints(robot)
    assert j.lifecycle is Lifecycle.UNCONFIGURED
    j.configure()
    assert j.lifecycle is Lifecycle.INACTIVE
    assert (j.read().status & JointStatus.BRAKE_ENGAGED).all()
    j.activate()
    assert j.write(JointCommand(np.zeros(j.n))) is WriteStatus.OK
    j.deactivate()
    assert j.lifecycle is Lifecycle.INACTIVE and j.plant.brakes.all()
    j.read()  # reading while inactive is allowed
    j.shutdown()
    j.shutdown()  # idempotent
    assert j.lifecycle is Lifecycle.FINALIZED


def test_write_before_activate_is_refused_with_a_hint(robot: RobotModel) -> None:
    j = make_joints(robot)
    with pytest.raises(LifecycleError, match=r"write\(\) needs the interface active; it is unconfigured"):
        j.write(JointCommand(np.zeros(j.n)))
    j.configure()
    with pytest.raises(LifecycleError, match=r"call activate\(\) first"):
        j.write(JointCommand(np.zeros(j.n)))


def test_read_before_configure_and_after_shutdown_are_refused(robot: RobotModel) -> None:
    j = make_joints(robot)
    with pytest.raises(LifecycleError, match=r"call configure\(\) first"):
        j.read()
    with j:
        j.configure()
        j.activate()
        j.read()
    assert j.lifecycle is Lifecycle.FINALIZED  # the with block shut it down (and deactivated first)
    assert j.plant.brakes.all()
    with pytest.raises(LifecycleError, match="it is finalized"):
        j.read()
    with pytest.raises(LifecycleError, match="it is finalized"):
        j.write(JointCommand(np.zeros(j.n)))


@pytest.mark.parametrize(
    ("steps", "call", "state"),
    [
        ([], "activate", "unconfigured"),
        (["configure"], "configure", "inactive"),
        (["configure"], "deactivate", "inactive"),
        (["configure", "activate"], "activate", "active"),
        (["shutdown"], "configure", "finalized"),
    ],
)
def test_transitions_from_the_wrong_state_are_refused(
    robot: RobotModel, steps: list[str], call: str, state: str
) -> None:
    j = make_joints(robot)
    for s in steps:
        getattr(j, s)()
    with pytest.raises(LifecycleError, match=rf"{call}\(\) needs the interface .*; it is {state}"):
        getattr(j, call)()


def test_nonfinite_command_is_never_sent_and_brakes_engage(robot: RobotModel) -> None:
    j = make_joints(robot)
    j.configure()
    j.activate()
    assert not j.plant.brakes.any()
    for bad in (np.nan, np.inf, -np.inf):
        tau = np.ones(j.n)
        tau[3] = bad
        assert j.write(JointCommand(tau)) is WriteStatus.REJECTED_NONFINITE
        assert j.plant.brakes.all()
        assert np.all(j.plant.tau_applied == 0.0)
        assert (j.read().status & JointStatus.BRAKE_ENGAGED).all()
        assert j.write(JointCommand(np.zeros(j.n))) is WriteStatus.OK  # a good command releases them
        assert not j.plant.brakes.any()
    # a brake command ignores its values, even NaN ones
    assert j.write(JointCommand(np.full(j.n, np.nan), brake=True)) is WriteStatus.OK
    j.shutdown()


@pytest.mark.parametrize("shape", [(4,), (6,), (5, 1), ()])
def test_wrong_shapes_are_refused(robot: RobotModel, shape: tuple[int, ...]) -> None:
    j = make_joints(robot)
    j.configure()
    j.activate()
    with pytest.raises(ValueError, match=r"command has shape .* this interface has 5 joints"):
        j.write(JointCommand(np.zeros(shape)))
    j.shutdown()


def test_unsupported_mode_is_refused_naming_the_supported_ones(robot: RobotModel) -> None:
    j = make_joints(robot)
    j.configure()
    j.activate()
    with pytest.raises(ValueError, match=r"does not support position commands; it supports \['torque'\]"):
        j.write(JointCommand(np.zeros(j.n), CommandMode.POSITION))
    j.shutdown()


def test_sim_driver_refuses_bad_construction(robot: RobotModel) -> None:
    with pytest.raises(ValueError, match="plant has 5 joints, 4 names given"):
        SimJointInterface(make_plant(robot), robot.joint_names[:4], period_s=1e-3)
    with pytest.raises(ValueError, match="clock must be"):
        SimJointInterface(make_plant(robot), robot.joint_names, period_s=1e-3, clock="fast")  # type: ignore[arg-type]


def test_wall_clock_driver_follows_the_monotonic_clock(robot: RobotModel) -> None:
    import time

    j = make_joints(robot, "wall")
    j.configure()
    j.activate()
    t0 = j.read().stamp_ns
    time.sleep(0.02)
    j.write(JointCommand(np.zeros(j.n)))
    t1 = j.read().stamp_ns
    assert 0.02e9 <= t1 - t0 < 1.0e9  # advanced by whole periods of wall time, not one period
    assert (t1 - t0) % 1_000_000 == 0
    j.shutdown()


def test_registry_names_unknown_drivers_and_lists_known_ones() -> None:
    from drivers.sim_backend.factory import plan_sim

    assert get_factory("sim") is plan_sim
    with pytest.raises(DriverNotFoundError, match=r"unknown driver 'simm'; known drivers: can_motor, sim"):
        get_factory("simm")


def test_registry_names_driver_and_module_when_import_fails() -> None:
    register_driver("broken", "no_such_package.backend:Driver")
    try:
        with pytest.raises(DriverNotFoundError, match=r"driver 'broken' \(no_such_package.backend:Driver\) cannot be "
                                                      r"imported: No module named 'no_such_package'"):
            get_factory("broken")
        register_driver("broken", "hal.types:JointState")
        with pytest.raises(DriverNotFoundError, match="is not a driver factory"):
            get_factory("broken")
    finally:
        _FACTORIES.pop("broken", None)
    with pytest.raises(ValueError, match="must look like"):
        register_driver("x", "no_colon")


def test_a_driver_must_implement_read_and_write() -> None:
    class Half(JointInterface):
        def _configure(self) -> None: ...

    with pytest.raises(TypeError, match="abstract"):
        Half(["a"])  # type: ignore[abstract]
