"""Patient profiles: per-joint range of motion and movement limits, from YAML.

A profile (``configs/patients/<name>.yaml``)::

    name: default
    description: "..."
    units: deg                 # angles in deg (deg/s, deg/s², deg/s³) or rad (the default: SI)
    speed_scale: 0.6           # 0 < s <= 1: every session plays s times slower than the limits allow
    rest: {shoulder_flexion: 10, ...}     # resting posture, every joint (the simulator starts here)
    joints:
      shoulder_flexion: {range: [-20, 140], max_velocity: 60, max_acceleration: 150, max_jerk: 1000}
      ...                      # every robot joint, by name
    max_interaction_torque: 8  # N·m the person may put on each joint (one number, or one per joint)
    simulated: {strength: 0.6, spasticity_gain: 2, ...}   # the sim backend's patient (docs/interaction.md)

The range of motion must lie within the robot's mechanical limits and the velocity limit may not exceed
the actuator's; the acceleration limit may not ask more than the actuator's peak torque can give
(``actuator_acceleration``). ``speed_scale`` s scales the limits as a slower playback of the same motion
(v·s, a·s², j·s³). ``max_interaction_torque`` turns on the interaction monitors (``safety.interaction``)
with that bound;
``simulated`` is kept as it is and checked by the simulator that uses it. Errors name the file, the key
(joint) and the value. Start-up only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exort.config import read_yaml
from exort.model import RobotModel
from exort.paths import CONFIG_DIR, find_config
from exort.trajectory.smoothing import Limits
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray

DEFAULT_PATIENT = CONFIG_DIR / "patients" / "default.yaml"

#: the highest jerk limit a patient profile may give [rad/s³] (57,296 deg/s³): the velocity and acceleration
#: limits are bounded by the actuators, the jerk by this (far above human motion; Ruckig needs it finite)
MAX_JERK = 1000.0
#: the highest ``max_interaction_torque`` [N·m]: about a healthy adult's elbow effort in therapy
MAX_INTERACTION_TORQUE = 20.0


def angle_scale(sec: Section) -> tuple[float, str]:
    """Read the ``units`` key (``deg`` or ``rad``): the factor to rad and the unit name."""
    unit = sec.choice("units", ("rad", "deg"), "rad")
    return (math.pi / 180.0 if unit == "deg" else 1.0), unit


def read_posture(
    sec: Section, name: str, joint_names: list[str], scale: float, base: FloatArray | None
) -> FloatArray:
    """A posture: a mapping joint name -> angle (file units). Joints not named keep ``base`` (every joint
    must be named when ``base`` is None). Returns rad."""
    p = sec.section(name)
    out = np.full(len(joint_names), np.nan) if base is None else np.array(base, dtype=float)
    for i, j in enumerate(joint_names):
        value = p.number(j, None)  # every joint name is taken, so a typo gets a suggestion
        if value is not None:
            out[i] = value * scale
    p.done()  # an unknown name (a typo) first, with its suggestion
    if base is None:
        missing = [j for i, j in enumerate(joint_names) if not np.isfinite(out[i])]
        if missing:
            raise sec.error(name, f"missing joint(s) {', '.join(missing)}; every joint needs a value here")
    return out


@dataclass(frozen=True)
class PatientProfile:
    """A patient's movement envelope, in rad, rad/s, rad/s², rad/s³ and robot joint order.

    Attributes:
        range_of_motion: (n, 2) lower and upper angle per joint [rad].
        base_limits: velocity, acceleration and jerk limits before ``speed_scale``.
        speed_scale: playback scale s in (0, 1].
        rest: the resting posture [rad].
        unit / unit_scale: the file's angle unit and its factor to rad (for messages in that unit).
        max_interaction_torque: the bound of the person's torque per joint [N·m]; None (the key absent):
            no interaction monitors.
        simulated: the simulated patient's section (None: the simulator runs without a patient).
    """

    name: str
    source: str
    description: str
    joint_names: list[str]
    range_of_motion: FloatArray
    base_limits: Limits
    speed_scale: float
    rest: FloatArray
    unit: str = "rad"
    unit_scale: float = 1.0
    max_interaction_torque: FloatArray | None = None
    simulated: Section | None = None

    @property
    def limits(self) -> Limits:
        """The limits every session move respects: ``base_limits`` scaled by ``speed_scale``."""
        return self.base_limits.scaled(self.speed_scale)

    def fmt(self, value_rad: float) -> str:
        """An angle in this profile's unit, for messages."""
        return f"{value_rad / self.unit_scale:.4g} {self.unit}"

    def outside(self, q: FloatArray, tol: float = 1e-9) -> int:
        """Index of the first joint of ``q`` outside the range of motion, or -1."""
        lo, hi = self.range_of_motion[:, 0], self.range_of_motion[:, 1]
        bad = np.flatnonzero((q < lo - tol) | (q > hi + tol))
        return int(bad[0]) if bad.size else -1


def actuator_acceleration(robot: RobotModel, rom: FloatArray, levels: int = 3) -> FloatArray:
    """Per joint, the least acceleration [rad/s²] its actuator can give that joint alone anywhere in the range
    of motion ``rom`` (n, 2) [rad]: min over poses of (τ_peak,i − |g_i(q)|) / M_ii(q).

    The poses are a grid of ``levels`` values per joint across the range (levels**n poses; 243 for 5 joints
    and 3 levels). A necessary condition only: moving several joints at once, and the velocity terms, ask
    more. Start-up only.
    """
    grid = np.meshgrid(*(np.linspace(lo, hi, levels) for lo, hi in rom), indexing="ij")
    least = np.full(robot.n, np.inf)
    for q in np.stack([g.ravel() for g in grid], axis=1):
        reach = (robot.torque_peak - np.abs(robot.gravity(q))) / np.diag(robot.mass_matrix(q))
        np.minimum(least, reach, out=least)
    return least


def _read_joint(j: Section, mech: FloatArray, velocity_limit: float, scale: float,
                unit: str) -> tuple[FloatArray, float, float, float]:
    """One joint's range of motion [rad] and its velocity, acceleration and jerk limits, checked against the
    robot's mechanical range ``mech`` [rad] and actuator velocity limit [rad/s]."""
    r = j.vector("range", 2, broadcast=False) * scale  # [lower, upper]
    if not r[0] < r[1]:
        raise j.error("range", f"lower {r[0] / scale:g} is not below upper {r[1] / scale:g} {unit}")
    if r[0] < mech[0] - 1e-9 or r[1] > mech[1] + 1e-9:
        raise j.error(
            "range",
            f"[{r[0] / scale:g}, {r[1] / scale:g}] {unit} leaves the robot's mechanical limits "
            f"[{mech[0] / scale:.4g}, {mech[1] / scale:.4g}] {unit}",
        )
    vel = j.number("max_velocity", lo=0.0) * scale
    acc = j.number("max_acceleration", lo=0.0) * scale
    jerk = j.number("max_jerk", lo=0.0, hi=MAX_JERK / scale) * scale  # the bound in the file's unit
    for key, value in (("max_velocity", vel), ("max_acceleration", acc), ("max_jerk", jerk)):
        j.require(key, value / scale, 0.0, strict=True)
    if vel > velocity_limit + 1e-9:
        raise j.error(
            "max_velocity",
            f"{vel / scale:g} {unit}/s exceeds the actuator's limit {velocity_limit / scale:.4g} {unit}/s",
        )
    j.done()
    return r, vel, acc, jerk


def _check_reachable_acceleration(joints: Section, robot: RobotModel, rom: FloatArray, acc: FloatArray,
                                  scale: float, unit: str) -> None:
    """Refuse an acceleration limit the actuator's peak torque cannot give (``actuator_acceleration``)."""
    reachable = actuator_acceleration(robot, rom)
    for i, jname in enumerate(robot.joint_names):
        if acc[i] > reachable[i]:
            raise joints.section(jname).error(
                "max_acceleration",
                f"{acc[i] / scale:g} {unit}/s² is more than the actuator can give: with its peak torque "
                f"{robot.torque_peak[i]:g} N·m, less what gravity takes, it accelerates this joint at "
                f"{reachable[i] / scale:.4g} {unit}/s² at the least favourable pose of the range of motion",
            )


def _read_joints(sec: Section, robot: RobotModel, scale: float, unit: str) -> tuple[FloatArray, Limits]:
    """The ``joints`` mapping: every robot joint's range of motion (n, 2) [rad] and its limits."""
    joints = sec.section("joints")
    rom = np.zeros((robot.n, 2))
    vel, acc, jerk = np.zeros(robot.n), np.zeros(robot.n), np.zeros(robot.n)
    for i, jname in enumerate(robot.joint_names):
        if joints.has(jname):
            rom[i], vel[i], acc[i], jerk[i] = _read_joint(
                joints.section(jname), robot.position_limits[i], robot.velocity_limit[i], scale, unit)
    joints.done()  # unknown joint names (typos) first, with a suggestion
    missing = [jn for jn in robot.joint_names if not joints.has(jn)]
    if missing:
        raise sec.error("joints", f"missing joint(s) {', '.join(missing)}: every robot joint needs a range and limits")
    _check_reachable_acceleration(joints, robot, rom, acc, scale, unit)
    return rom, Limits(vel, acc, jerk)


def load_patient(path: str | Path, robot: RobotModel) -> PatientProfile:
    """Load and check a patient profile against ``robot``'s joints and limits.

    Raises:
        ConfigError: naming the file, the key (joint) and the value at fault.
    """
    p = find_config(path, "patients", "no such patient profile")
    sec = Section(read_yaml(p), str(p))
    name = sec.take("name", str, p.stem)
    description = sec.take("description", str, "")
    scale, unit = angle_scale(sec)
    speed = sec.number("speed_scale", 1.0, lo=0.0, hi=1.0)
    sec.require("speed_scale", speed, 0.0, strict=True)
    rom, limits = _read_joints(sec, robot, scale, unit)
    rest = read_posture(sec, "rest", robot.joint_names, scale, None)
    interaction = sec.vector("max_interaction_torque", robot.n, None)
    if interaction is not None:
        sec.require("max_interaction_torque", interaction, 0.0, strict=True, joints=robot.joint_names)
        if not (interaction <= MAX_INTERACTION_TORQUE).all():
            raise sec.error("max_interaction_torque",
                            f"at most {MAX_INTERACTION_TORQUE:g} N·m, got {interaction.max():g}")
    simulated = sec.section("simulated") if sec.has("simulated") else None
    sec.done()
    profile = PatientProfile(name, str(p), description, list(robot.joint_names), rom, limits, speed, rest, unit, scale,
                             interaction, simulated)
    bad = profile.outside(rest)
    if bad >= 0:
        jn = robot.joint_names[bad]
        raise ConfigError(
            f"{profile.fmt(rest[bad])} is outside the patient's range of motion "
            f"[{profile.fmt(rom[bad, 0])}, {profile.fmt(rom[bad, 1])}]",
            file=str(p), key=f"rest.{jn}",
        )
    return profile
