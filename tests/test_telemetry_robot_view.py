"""The 3D view's joint transforms: the same as Rerun's URDF joints, and chained they put the hand where
Pinocchio's forward kinematics does."""

from __future__ import annotations

import numpy as np
import rerun as rr
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from exort.model import RobotModel, load_robot
from exort.paths import DEFAULT_ROBOT
from exort.telemetry.robot_view import RobotView, _quat_xyzw_from_rpy

URDF = DEFAULT_ROBOT.parent / "exo5.urdf"
ROBOT = load_robot()


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate v by the unit quaternion q (x, y, z, w)."""
    u, w = q[:3], q[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def hand_from_transforms(view: RobotView, q: np.ndarray) -> np.ndarray:
    """Chain the logged joint transforms and the URDF's fixed joints from base_link to the hand."""
    trans, quat = view.transforms(q[None, :])
    tree = rr.urdf.UrdfTree.from_file_path(URDF)
    by_child = {j.child: (trans[i], quat[i], j.parent) for i, j in enumerate(view.joints)}
    for j in tree.joints():
        if j.joint_type == "fixed":
            by_child[j.child_link] = (np.array(j.origin_xyz), _quat_xyzw_from_rpy(j.origin_rpy), j.parent_link)
    frame, p = ROBOT.hand_frame, np.zeros(3)
    while frame in by_child:  # p in the parent frame = R p + t, up to the root
        t, r, parent = by_child[frame]
        p = rotate(r, p) + t
        frame = parent
    assert frame == "base_link"
    return p


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, 5, elements=st.floats(-1.0, 1.0)))
def test_hand_position_matches_pinocchio(u: np.ndarray) -> None:
    robot: RobotModel = ROBOT
    lo, hi = robot.position_limits[:, 0], robot.position_limits[:, 1]
    q = lo + (u + 1.0) / 2.0 * (hi - lo)
    view = RobotView(URDF, robot.joint_names)
    np.testing.assert_allclose(hand_from_transforms(view, q), robot.hand_position(q), atol=1e-9)


def test_transforms_match_rerun_urdf_joints() -> None:
    view = RobotView(URDF, ROBOT.joint_names)
    tree = rr.urdf.UrdfTree.from_file_path(URDF)
    q = np.array([[0.3, -0.2, 0.5, 1.1, -0.7], [1.0, 0.4, -0.3, 0.2, 0.9]])
    trans, quat = view.transforms(q)
    for k in range(q.shape[0]):
        for c, name in enumerate(ROBOT.joint_names):
            ref = tree.get_joint_by_name(name).compute_transform(float(q[k, c]))  # type: ignore[union-attr]
            i = k * len(ROBOT.joint_names) + c
            np.testing.assert_allclose(trans[i], ref.translation.as_arrow_array().to_pylist()[0], atol=1e-6)
            # Rerun stores float32; q and −q are the same rotation
            r = np.array(ref.quaternion.as_arrow_array().to_pylist()[0])
            assert min(np.abs(quat[i] - r).max(), np.abs(quat[i] + r).max()) < 1e-6
