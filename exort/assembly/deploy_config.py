"""Deploy config files for the CAN driver: a path (or a name in ``configs/deploy/``) to a ``DeployConfig``.

``load_deploy`` parses the YAML (``exort.config.read_yaml``) and hands the mapping to the driver's own
reader, ``drivers.can_motor.deploy.parse_deploy``, with the robot's peak torques; the rules of a CAN
deploy config live there. For ``exort check``, ``exort emulate``, ``exort doctor``, tests and benchmarks;
``exort run`` reads its deploy config through the driver registry (``exort.assembly.build``).
Start-up only.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from drivers.can_motor.config import DeployConfig
from drivers.can_motor.deploy import TorquePeaks, parse_deploy
from exort.config import read_yaml
from exort.model import RobotModel
from exort.paths import PACKAGE_DIR, resolve
from hal.config_section import Section
from hal.types import CommandMode


def load_deploy(path: str | Path, *, enforce_bus_load: bool = True, joint_names: Sequence[str] | None = None,
                robot: RobotModel | None = None, command_mode: CommandMode | None = None) -> DeployConfig:
    """Load a deploy config (a path, or a name in ``configs/deploy/``).

    Args:
        enforce_bus_load: refuse a config whose bus load at its rate exceeds ``bus.max_load``.
        joint_names: the robot's joints; the drives must name exactly these, in this order.
        robot: the robot model: no drive's max torque may exceed its joint's peak torque, and the drives
            must name its joints. Without it, the default robot (``configs/robot/exo5.yaml``) bounds the
            max torques when ``joint_names`` are its joints.
        command_mode: the one kind of command the caller writes (``parse_deploy``).

    Raises:
        ConfigError: naming the file and the key.
    """
    if robot is not None and joint_names is None:
        joint_names = list(robot.joint_names)
    p = resolve(path, "deploy")
    top = Section(read_yaml(p), str(p))
    return parse_deploy(top, enforce_bus_load=enforce_bus_load, joint_names=joint_names,
                        peaks=_peak_torques(robot, joint_names), command_mode=command_mode)


def robot_file(robot: RobotModel) -> str:
    """The robot config file as errors name it: relative to the repository when it is in it."""
    source = Path(robot.source).resolve()
    return str(source.relative_to(PACKAGE_DIR)) if source.is_relative_to(PACKAGE_DIR) else str(source)


def _peak_torques(robot: RobotModel | None, joint_names: Sequence[str] | None) -> TorquePeaks | None:
    """The peak torques of ``robot``, else of the default robot when ``joint_names`` are its joints."""
    if robot is None:
        if joint_names is None:
            return None
        from exort.model import load_robot

        robot = load_robot()
        if list(robot.joint_names) != list(joint_names):
            return None  # some other robot's joints: its torques are not known here
    return TorquePeaks.of(robot.joint_names, robot.torque_peak, robot_file(robot))

