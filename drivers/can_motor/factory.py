"""The ``can_motor`` driver's factory: ``CanMotorInterface`` on the drives of a CAN deploy config.

``plan_can_motor`` reads the deploy config (``deploy.parse_deploy``, with the robot's joints and peak
torques) and refuses what real drives cannot run: a rate other than the config's SYNC rate, a pacing
policy or lockstep (simulated time), fault drills. ``CanPlan.build`` wires the config's CAN e-stop frame
to the caller's e-stop input, captures the bus when asked (``--can-log``) and, under ``--emulate``, runs
on drives emulated in this process (``emulator.in_process``, the only import of the emulator here). The summary section
(``"can"``) and its printed lines are ``CanMotorInterface.summary`` and ``format_can``. Start-up only.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drivers.can_motor.capture import FORMATS
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.deploy import TorquePeaks, parse_deploy
from hal.errors import ConfigError
from hal.factory import DriverPlan, DriverRequest, JointsSpec, PositionQuantum
from hal.interface import JointInterface

if TYPE_CHECKING:
    from drivers.sim_backend.build import PlantRobot


class CanPlan(DriverPlan):
    """A loaded CAN deploy config; the loop runs at its SYNC rate."""

    summary_key = "can"

    def __init__(self, config: DeployConfig, capture: Path | None = None, emulated: PlantRobot | None = None) -> None:
        self.config = config
        self.capture = capture
        self.emulated = emulated  # the robot whose drives are emulated in this process (--emulate)
        self.rate_hz = config.rate_hz
        if config.velocity_mapped:  # else the driver differentiates position: no frozen velocity to check
            self.position_quantum = PositionQuantum(tuple(d.scaling.rad_per_count for d in config.drives),
                                                    "drives (2π / (counts_per_rev × gear_ratio))")

    def build(self, spec: JointsSpec) -> JointInterface:
        from drivers.can_motor.master import CanMotorInterface

        estop = spec.on_estop
        options: dict[str, Any] = {"clock": spec.clock, "can_log": self.capture,
                                   "on_estop": None if estop is None else lambda pressed: estop(pressed, "CAN e-stop")}
        if self.emulated is not None:
            from drivers.can_motor.emulator.in_process import EmulatedCanMotor

            return EmulatedCanMotor(self.config, list(spec.joint_names), self.emulated, spec.q0, **options)
        return CanMotorInterface(self.config, list(spec.joint_names), **options)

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
    if request.policy not in ("realtime", "sync"):
        raise ConfigError(f"{request.policy} paces a simulated plant; a CAN bus runs real drives in real time: use "
                          "policy: realtime (or sync, with bus.sync: kernel)", file=file, key="scheduler.policy")
    if (request.policy == "sync") != (config.bus.sync == "kernel"):
        raise ConfigError("policy sync paces the loop on the kernel's SYNC, and bus.sync: kernel needs it (a loop "
                          "that also sleeps to its own deadlines waits twice): use both or neither", file=file,
                          key="scheduler.policy")
    if request.capture is not None and request.capture.suffix.lower() not in FORMATS:
        raise ConfigError(f"--can-log {request.capture}: the format must be one of {', '.join(FORMATS)}")
    if request.lockstep:
        raise ConfigError("--fast (lockstep) needs the simulator; the can_motor backend runs in real time")
    if request.drills:
        raise ConfigError("--inject drills run on the simulator only (--backend sim)")
    return CanPlan(config, request.capture, _emulated_robot(request, config) if request.emulate else None)


def _emulated_robot(request: DriverRequest, config: DeployConfig) -> PlantRobot:
    """The robot whose drives ``--emulate`` emulates; refuses a bus that may carry real drives."""
    bus = config.bus
    if not (bus.interface == "virtual" or (bus.interface == "socketcan" and bus.channel.startswith("vcan"))):
        raise ConfigError(f"--emulate: bus {bus.interface}/{bus.channel} may carry real drives; emulated drives "
                          "run only on the virtual interface or a vcan channel", file=request.deploy.file, key="bus")
    from drivers.sim_backend.build import PlantRobot  # here: only the emulator needs pinocchio

    if not isinstance(request.robot, PlantRobot):
        raise TypeError(f"--emulate needs the robot's dynamics (drivers.sim_backend.build.PlantRobot), not a "
                        f"{type(request.robot).__name__}")
    return request.robot


def format_can(can: Mapping[str, Any]) -> str:
    """The CAN lines of the summary: bus counters, drive states and the drive / bus events."""
    lines = [f"CAN: {can['cycles']} cycles, {can['missed_tpdos']} TPDOs missed ({can['missed_cycles']} cycles), "
             f"{can['late_tpdos']} late, {can['malformed_frames']} malformed, {can['error_frames']} error frames, "
             f"bus {can['bus_state']} (worst {can['worst_bus_state']})",
             "  drives: " + ", ".join(f"{j} {s}" for j, s in can["drive_states"].items())]
    lines += [f"  {e}" for e in can["events"][:10]]
    return "\n".join(lines)
