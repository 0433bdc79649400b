"""The robot model: the URDF in Pinocchio plus the actuator data of the robot YAML.

``load_robot`` builds the nominal model that controllers hold; ``RobotModel.perturbed`` derives the
uncertain plant of the paper's scenario 2 (scaled link lengths, masses and centres of mass, a hand
payload). Start-up only: nothing here runs in the control cycle except the methods documented as
real-time safe.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from exort.config import read_yaml
from exort.paths import DEFAULT_ROBOT
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray


@dataclass
class RobotModel:
    """A Pinocchio model with exort's per-joint actuator data, in the config's joint order.

    All arrays have shape (n,) except ``position_limits`` (n, 2). Units: rad, rad/s, N·m, N·m/s,
    N·m·s/rad, kg·m². ``model.armature`` holds the reflected rotor inertia, so Pinocchio's ABA and CRBA
    include it.
    """

    name: str
    source: str
    model: pin.Model
    joint_names: list[str]
    position_limits: FloatArray
    velocity_limit: FloatArray
    torque_peak: FloatArray
    torque_continuous: FloatArray
    torque_rate_limit: FloatArray
    viscous_friction: FloatArray
    coulomb_friction: FloatArray
    brake_torque: FloatArray
    hand_frame: str
    coulomb_velocity: float = 0.01
    description: str = "nominal"
    _data: pin.Data | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def armature(self) -> FloatArray:
        return np.asarray(self.model.armature, dtype=float)

    @property
    def hand_frame_id(self) -> int:
        return int(self.model.getFrameId(self.hand_frame))

    @property
    def data(self) -> pin.Data:
        """A Data object owned by this model (for start-up helpers; controllers make their own)."""
        if self._data is None:
            self._data = self.model.createData()
        return self._data

    def gravity(self, q: FloatArray) -> FloatArray:
        """g(q) [N·m]. Real-time safe (one RNEA pass)."""
        return np.asarray(pin.computeGeneralizedGravity(self.model, self.data, q))

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """M(q) including armature [kg·m²], symmetric."""
        M = np.array(pin.crba(self.model, self.data, q))
        return np.triu(M) + np.triu(M, 1).T

    def friction(self, dq: FloatArray, out: FloatArray | None = None, work: FloatArray | None = None) -> FloatArray:
        """Joint friction torque [N·m] at velocity dq: viscous plus tanh-smoothed Coulomb (as the plant),
        b q̇ + τ_c tanh(q̇/v_c). A new array, or, given ``out`` and ``work`` (n,; ``work`` overwritten), written
        into ``out`` with the same operations, allocating nothing (real-time safe)."""
        if out is None or work is None:
            return self.viscous_friction * dq + self.coulomb_friction * np.tanh(dq / self.coulomb_velocity)
        coulomb = np.multiply(self.coulomb_friction, np.tanh(np.divide(dq, self.coulomb_velocity, out=out), out=out),
                              out=out)
        return np.add(np.multiply(self.viscous_friction, dq, out=work), coulomb, out=out)

    def hand_position(self, q: FloatArray) -> FloatArray:
        """Position of the hand frame in the base frame [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[self.hand_frame_id].translation)

    def perturbed(
        self,
        *,
        length_scale: float = 1.0,
        mass_scale: float = 1.0,
        com_scale: float | None = None,
        payload: float = 0.0,
    ) -> RobotModel:
        """A copy with every link length × ``length_scale``, every mass × ``mass_scale``, every centre
        of mass × ``com_scale`` (default: ``length_scale``) and a point ``payload`` [kg] at the hand.

        Rotational inertias about the COM scale as mass × length², as for a geometrically similar
        segment. With com_scale = length_scale the gravity torques scale exactly by
        mass_scale × length_scale (plus the payload's own term). Armature and friction are unchanged.
        """
        if length_scale <= 0 or mass_scale <= 0 or payload < 0:
            raise ValueError("length_scale and mass_scale must be > 0 and payload >= 0")
        cs = length_scale if com_scale is None else com_scale
        m = self.model.copy()
        for j in range(1, m.njoints):
            pl = m.jointPlacements[j]
            m.jointPlacements[j] = pin.SE3(pl.rotation, pl.translation * length_scale)
            inertia = m.inertias[j]
            m.inertias[j] = pin.Inertia(
                inertia.mass * mass_scale,
                inertia.lever * cs,
                inertia.inertia * mass_scale * length_scale**2,
            )
        for f in m.frames:
            f.placement = pin.SE3(f.placement.rotation, f.placement.translation * length_scale)
        if payload > 0:
            frame = m.frames[m.getFrameId(self.hand_frame)]
            point_mass = pin.Inertia(payload, np.zeros(3), np.eye(3) * 1e-6)
            m.inertias[frame.parentJoint] = m.inertias[frame.parentJoint] + frame.placement.act(point_mass)
        parts = [f"length×{length_scale:g}", f"mass×{mass_scale:g}", f"com×{cs:g}", f"payload {payload:g} kg"]
        return replace(self, model=m, description=", ".join(parts), _data=None)

    def __deepcopy__(self, memo: dict[int, object]) -> RobotModel:
        new = copy.copy(self)
        new.model = self.model.copy()
        new._data = None
        return new


def _urdf_model(urdf: Path, path: Path, gravity: FloatArray) -> pin.Model:
    """The Pinocchio model of ``urdf`` (named by the robot YAML ``path``) under ``gravity`` [m/s²]."""
    if not urdf.is_file():
        raise ConfigError(f"URDF {urdf} not found", file=str(path), key="urdf")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise ConfigError(f"cannot parse URDF: {exc}", file=str(urdf)) from None
    model.gravity.linear = gravity
    return model


def _actuator_arrays(joints: list[Section]) -> tuple[FloatArray, dict[str, FloatArray], FloatArray]:
    """The joints' position limits (n, 2) [rad], the ``RobotModel`` per-joint arrays by field name, and the
    armature [kg·m²]."""

    def col(name: str, lo: float = 0.0) -> FloatArray:
        return np.array([j.number(name, lo=lo) for j in joints])

    pos = np.array([j.vector("position_limits", 2, broadcast=False) for j in joints])
    arrays = {
        "velocity_limit": col("velocity_limit"),
        "torque_peak": col("torque_peak"),
        "torque_continuous": col("torque_continuous"),
        "torque_rate_limit": col("torque_rate_limit"),
        "viscous_friction": col("viscous_friction"),
        "coulomb_friction": col("coulomb_friction"),
        "brake_torque": col("brake_torque"),
    }
    armature = col("armature")
    for j in joints:
        j.done()
    return pos, arrays, armature


def _check_limits_agree(model: pin.Model, names: list[str], pos: FloatArray, arrays: dict[str, FloatArray],
                        path: Path) -> None:
    """Refuse an empty position range, a continuous torque above the peak, or YAML limits that differ from
    the URDF's (one source must not silently win)."""
    for i, name in enumerate(names):
        k = f"joints[{i}]"
        if not pos[i, 0] < pos[i, 1]:
            raise ConfigError(f"{name}: lower limit {pos[i, 0]} is not below upper {pos[i, 1]}", file=str(path), key=k)
        if arrays["torque_continuous"][i] > arrays["torque_peak"][i]:
            raise ConfigError(f"{name}: continuous torque exceeds peak", file=str(path), key=k)
        urdf_limits = (model.lowerPositionLimit[i], model.upperPositionLimit[i], model.effortLimit[i],
                       model.velocityLimit[i])
        ours = (pos[i, 0], pos[i, 1], arrays["torque_peak"][i], arrays["velocity_limit"][i])
        if not np.allclose(urdf_limits, ours):
            raise ConfigError(
                f"{name}: URDF limits (lower, upper, effort, velocity) {tuple(map(float, urdf_limits))} "
                f"differ from the YAML's {tuple(map(float, ours))}",
                file=str(path),
                key=k,
            )


def load_robot(path: str | Path = DEFAULT_ROBOT) -> RobotModel:
    """Load the robot YAML and its URDF.

    Raises:
        ConfigError: a key is missing or wrong, the URDF's joints differ from the YAML's list, or the
            URDF limits disagree with the YAML (one source must not silently win).
    """
    path = Path(path)
    sec = Section(read_yaml(path), str(path))
    urdf = path.parent / sec.take("urdf", str)
    hand_frame = sec.take("hand_frame", str)
    gravity = sec.vector("gravity", 3)
    coulomb_velocity = sec.number("coulomb_velocity", 0.01, lo=1e-6)
    joints = sec.sections("joints")
    sec.done()
    model = _urdf_model(urdf, path, gravity)
    names = [model.names[j] for j in range(1, model.njoints)]
    yaml_names = [j.take("name", str) for j in joints]
    if names != yaml_names:
        raise ConfigError(f"joint list {yaml_names} differs from the URDF's {names}", file=str(path), key="joints")
    if not model.existFrame(hand_frame):
        raise ConfigError(f"frame {hand_frame!r} is not in {urdf.name}", file=str(path), key="hand_frame")
    pos, arrays, armature = _actuator_arrays(joints)
    _check_limits_agree(model, names, pos, arrays, path)
    model.armature = armature
    return RobotModel(
        name=model.name,
        source=str(path),
        model=model,
        joint_names=names,
        position_limits=pos,
        hand_frame=hand_frame,
        coulomb_velocity=coulomb_velocity,
        **arrays,  # type: ignore[arg-type]
    )
