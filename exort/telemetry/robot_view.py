"""The 3D view: the robot's URDF twice, the measured arm solid and the desired pose translucent.

Both arms are loaded with Rerun's URDF loader (``rerun.urdf.UrdfTree``: static joint origins and the
frames of every link); the desired arm's frames carry the prefix ``desired/``. Each arm's root link is
attached with an identity transform to its entity's implicit frame (``tf#/robot_measured``), so both
trees hang from the view's root. exo5's URDF has no visual
meshes (it is a dynamics model), so each link also gets simple geometry attached to its frame: a capsule
along every segment to a child joint and a sphere at every revolute joint.

Joint motion is logged in batches: for a block of k samples, the transforms of all revolute joints of
one arm go out in ONE ``send_columns`` call (k × joints rows on one entity; Rerun resolves them by
child frame). The transform of a revolute joint at angle θ is its URDF origin (xyz, rpy) followed by a
rotation of θ about its axis; ``UrdfJoint.compute_transform`` gives the same result (tested).

Runs in the telemetry writer's thread, never in the control loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from exort.telemetry.entities import CYCLE, ROBOT_DESIRED, ROBOT_MEASURED, TIME
from hal.types import FloatArray

DESIRED_PREFIX = "desired/"
MEASURED_COLOR = (90, 140, 200, 255)
DESIRED_COLOR = (255, 150, 40, 90)  # translucent
SEGMENT_RADIUS = 0.025  # [m]
JOINT_RADIUS = 0.035  # [m]


def _quat_xyzw_from_rpy(rpy: tuple[float, float, float]) -> FloatArray:
    """Quaternion (x, y, z, w) of URDF roll-pitch-yaw (fixed axes X, Y, Z: R = Rz(y) Ry(p) Rx(r))."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])


def _quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a ⊗ b of (…, 4) xyzw quaternions (broadcasts)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def _quat_z_to(direction: FloatArray) -> FloatArray:
    """The shortest-arc quaternion (xyzw) turning +z onto ``direction`` (unit or not)."""
    d = direction / np.linalg.norm(direction)
    if d[2] < -1.0 + 1e-9:
        return np.array([1.0, 0.0, 0.0, 0.0])  # half turn about x
    q = np.array([-d[1], d[0], 0.0, 1.0 + d[2]])  # axis z × d, angle from 1 + cos
    return q / np.linalg.norm(q)


@dataclass(frozen=True, slots=True)
class _Joint:
    """A revolute joint of the URDF: its index in the state vector, origin, axis and frame names."""

    index: int
    origin_xyz: FloatArray
    origin_quat: FloatArray
    axis: FloatArray
    parent: str
    child: str


class RobotView:
    """Logs the two arms of the 3D view for one URDF and the controlled joints' order.

    Args:
        urdf: path to the URDF.
        joint_names: the state vector's joint names (every one must be a revolute URDF joint).

    Raises:
        ValueError: a joint name is not a revolute/continuous joint of the URDF.
    """

    def __init__(self, urdf: str | Path, joint_names: list[str] | tuple[str, ...]) -> None:
        self.urdf = str(urdf)
        tree = rr.urdf.UrdfTree.from_file_path(self.urdf)
        self._tree = tree
        self.joints: list[_Joint] = []
        for i, name in enumerate(joint_names):
            j = tree.get_joint_by_name(name)
            if j is None or j.joint_type not in ("revolute", "continuous"):
                raise ValueError(f"{self.urdf}: joint {name!r} is not a revolute joint of the URDF")
            self.joints.append(_Joint(
                i, np.array(j.origin_xyz, dtype=float), _quat_xyzw_from_rpy(j.origin_rpy),
                np.array(j.axis, dtype=float) / np.linalg.norm(j.axis), j.parent_link, j.child_link,
            ))
        self._segments: list[tuple[str, FloatArray]] = [
            (j.parent_link, np.array(j.origin_xyz, dtype=float))
            for j in tree.joints()
            if np.linalg.norm(j.origin_xyz) > 1e-6
        ]
        self._revolute_children = [j.child_link for j in tree.joints() if j.joint_type in ("revolute", "continuous")]
        self._root = tree.root_link().name

    def transforms(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint transforms for a (k, n) block of joint angles: translations (k·m, 3) and quaternions
        (k·m, 4) xyzw, row-major by sample then joint (m revolute joints)."""
        k = q.shape[0]
        m = len(self.joints)
        trans = np.empty((k, m, 3))
        quat = np.empty((k, m, 4))
        for c, j in enumerate(self.joints):
            half = 0.5 * q[:, j.index]
            rot = np.empty((k, 4))
            rot[:, :3] = np.sin(half)[:, None] * j.axis
            rot[:, 3] = np.cos(half)
            quat[:, c] = _quat_mul(j.origin_quat, rot)
            trans[:, c] = j.origin_xyz
        return trans.reshape(k * m, 3), quat.reshape(k * m, 4)

    def log_static(self, rec: rr.RecordingStream) -> None:
        """Log both URDF trees (static transforms, frames) and the link geometry, static."""
        for root, prefix, color in (
            (ROBOT_MEASURED, None, MEASURED_COLOR),
            (ROBOT_DESIRED, DESIRED_PREFIX, DESIRED_COLOR),
        ):
            tree = rr.urdf.UrdfTree.from_file_path(
                self.urdf, root, frame_prefix=prefix, static_transform_entity_path=f"/{root}/tf_static"
            )
            tree.log_urdf_to_recording(rec)
            p = prefix or ""
            # hang the URDF's root link under the entity tree (its frame tree is otherwise a separate root)
            rec.log(
                f"{root}/root_link",
                rr.Transform3D(translation=[0.0, 0.0, 0.0], parent_frame=f"tf#/{root}", child_frame=p + self._root),
                static=True,
            )
            for link, end in self._segments:
                length = float(np.linalg.norm(end))
                rec.log(
                    f"{root}/geometry/{link}",
                    rr.Capsules3D(
                        lengths=[length], radii=[SEGMENT_RADIUS], translations=[[0.0, 0.0, 0.0]],
                        quaternions=[rr.Quaternion(xyzw=_quat_z_to(end))], colors=[color],
                    ),
                    rr.CoordinateFrame(p + link),
                    static=True,
                )
            for link in self._revolute_children:
                rec.log(
                    f"{root}/geometry/{link}_joint",
                    rr.Ellipsoids3D(half_sizes=[[JOINT_RADIUS] * 3], colors=[color], fill_mode="solid"),
                    rr.CoordinateFrame(p + link),
                    static=True,
                )

    def log_poses(
        self,
        rec: rr.RecordingStream,
        t: FloatArray,
        cycle: FloatArray,
        q: FloatArray,
        q_d: FloatArray | None,
    ) -> None:
        """Log the measured (and desired) joint transforms of k samples, one ``send_columns`` per arm.

        Args:
            t: sample times [s], shape (k,) (the ``time`` timeline).
            cycle: cycle numbers, shape (k,) (the ``cycle`` timeline).
            q, q_d: measured and desired joint angles [rad], shape (k, n); q_d may be None.
        """
        m = len(self.joints)
        k = q.shape[0]
        if k == 0 or m == 0:
            return
        indexes = [
            rr.TimeColumn(TIME, duration=np.repeat(t, m)),
            rr.TimeColumn(CYCLE, sequence=np.repeat(cycle.astype(np.int64), m)),
        ]
        for root, prefix, angles in ((ROBOT_MEASURED, "", q), (ROBOT_DESIRED, DESIRED_PREFIX, q_d)):
            if angles is None:
                continue
            trans, quat = self.transforms(angles)
            rec.send_columns(
                f"{root}/joint_transforms",
                indexes=indexes,
                columns=rr.Transform3D.columns(
                    translation=trans,
                    quaternion=quat,
                    parent_frame=[prefix + j.parent for j in self.joints] * k,
                    child_frame=[prefix + j.child for j in self.joints] * k,
                ),
            )
