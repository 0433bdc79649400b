"""The ``can_motor`` driver's factory: ``CanMotorInterface`` on the drives of a CAN deploy config.

``plan_can_motor`` reads the deploy config (``deploy.parse_deploy``, with the robot's joints and peak
torques) and refuses what real drives cannot run: a rate other than the config's SYNC rate, a pacing
policy or lockstep (simulated time), fault drills. ``CanPlan.build`` wires the config's CAN e-stop frame
to the caller's e-stop input and captures the bus when asked (``--can-log``). The summary section
(``"can"``) and its printed lines are ``CanMotorInterface.summary`` and ``format_can``. Start-up only.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from drivers.can_motor.capture import FORMATS
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.deploy import TorquePeaks, parse_deploy
from hal.errors import ConfigError
from hal.factory import DriverPlan, DriverRequest, JointsSpec, PositionQuantum
from hal.interface import JointInterface


class CanPlan(DriverPlan):
    """A loaded CAN deploy config; the loop runs at its SYNC rate."""

    summary_key = "can"

    def __init__(self, config: DeployConfig, capture: Path | None = None) -> None:
        self.config = config
        self.capture = capture
        self.rate_hz = config.rate_hz
        if config.velocity_mapped:  # else the driver differentiates position: no frozen velocity to check
            self.position_quantum = PositionQuantum(tuple(d.scaling.rad_per_count for d in config.drives),
                                                    "drives (2π / (counts_per_rev × gear_ratio))")

    def build(self, spec: JointsSpec) -> JointInterface:
        from drivers.can_motor.master import CanMotorInterface

        estop = spec.on_estop
        return CanMotorInterface(self.config, list(spec.joint_names), clock=spec.clock, can_log=self.capture,
                                 on_estop=None if estop is None else lambda pressed: estop(pressed, "CAN e-stop"))

    def format_summary(self, section: Mapping[str, object]) -> str:
        return format_can(section)

    def counters(self, joints: JointInterface) -> object | None:
        return getattr(joints, "stats", None)  # CanMotorInterface.stats: the cycle counters


def plan_can_motor(request: DriverRequest) -> CanPlan:
    """Read a CAN deploy config for ``exort run``. Raises ConfigError naming the file and the key."""
    robot = request.robot
    file = request.deploy.file
    config = parse_deploy(request.deploy, joint_names=robot.joint_names, command_mode=request.command_mode,
                          peaks=TorquePeaks.of(robot.joint_names, robot.torque_peak, request.robot_file))
    if request.rate_given and request.rate_hz != config.rate_hz:
        raise ConfigError(f"--rate {request.rate_hz:g} Hz differs from the CAN config's rate_hz {config.rate_hz:g}; "
                          "change the config (its bus load is checked there)", file=file)
    if request.policy != "realtime":
        raise ConfigError(f"{request.policy} paces a simulated plant; a CAN bus runs real drives in real time: use "
                          "policy: realtime", file=file, key="scheduler.policy")
    if request.capture is not None and request.capture.suffix.lower() not in FORMATS:
        raise ConfigError(f"--can-log {request.capture}: the format must be one of {', '.join(FORMATS)}")
    if request.lockstep:
        raise ConfigError("--fast (lockstep) needs the simulator; the can_motor backend runs in real time")
    if request.drills:
        raise ConfigError("--inject drills run on the simulator only (--backend sim)")
    return CanPlan(config, request.capture)


def format_can(can: Mapping[str, Any]) -> str:
    """The CAN lines of the summary: bus counters, drive states and the drive / bus events."""
    lines = [f"CAN: {can['cycles']} cycles, {can['missed_tpdos']} TPDOs missed ({can['missed_cycles']} cycles), "
             f"{can['late_tpdos']} late, {can['malformed_frames']} malformed, {can['error_frames']} error frames, "
             f"bus {can['bus_state']} (worst {can['worst_bus_state']})",
             "  drives: " + ", ".join(f"{j} {s}" for j, s in can["drive_states"].items())]
    lines += [f"  {e}" for e in can["events"][:10]]
    return "\n".join(lines)
