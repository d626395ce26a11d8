"""rrr3_common.visualization: marker points equal rrr3_model's kinematics (1e-12), messages."""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from visualization_msgs.msg import Marker, MarkerArray

from rrr3_common.stamps import msg_stamp_ns
from rrr3_common.visualization import (
    FRAME_ID,
    MECHANISM_NAMESPACES,
    Trail,
    fill_marker_array,
    fill_pose_stamped,
    mechanism_markers,
    path_marker,
    planar_quaternion,
)
from rrr3_model import kinematics as kin
from rrr3_model.geometry import mechanism_geometry
from rrr3_model.params import load_robot_params

TOL = 1e-12
PARAMS = load_robot_params()
POSES = [np.asarray(PARAMS.home_pose) + d for d in
         ([0, 0, 0], [0.08, -0.05, 0.1], [-0.1, 0.07, -0.2], [0.03, 0.1, 0.3])]


def _xy(marker: Marker) -> np.ndarray:
    assert all(p.z == 0.0 for p in marker.points)
    return np.array([[p.x, p.y] for p in marker.points])


@pytest.mark.parametrize("pose", POSES)
def test_marker_points_are_the_kinematics_points(pose):
    msg = fill_marker_array(MarkerArray(), mechanism_markers(mechanism_geometry(PARAMS, pose)),
                            1_500_000_000)
    by_ns = {m.ns: m for m in msg.markers}
    assert tuple(m.ns for m in msg.markers) == MECHANISM_NAMESPACES
    o = PARAMS.base_positions
    th = kin.inverse_kinematics(PARAMS, pose)
    e, p = kin.elbows(PARAMS, th), kin.platform_joints(PARAMS, pose)
    assert np.max(np.abs(_xy(by_ns["base"]) - o[[0, 1, 2, 0]])) < TOL
    assert np.max(np.abs(_xy(by_ns["motors"]) - o)) < TOL
    assert np.max(np.abs(_xy(by_ns["active_links"]) - np.stack([o, e], 1).reshape(-1, 2))) < TOL
    assert np.max(np.abs(_xy(by_ns["passive_links"]) - np.stack([e, p], 1).reshape(-1, 2))) < TOL
    assert np.max(np.abs(_xy(by_ns["joints"]) - np.vstack([e, p]))) < TOL
    assert np.max(np.abs(_xy(by_ns["platform"]) - p[[0, 1, 2, 0]])) < TOL
    # the drawn links have the robot's lengths
    seg = _xy(by_ns["passive_links"]).reshape(3, 2, 2)
    assert np.max(np.abs(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) - PARAMS.l2)) < TOL
    for m in msg.markers:
        assert m.header.frame_id == FRAME_ID == "world"
        assert msg_stamp_ns(m.header.stamp) == 1_500_000_000
        assert m.action == Marker.ADD and m.pose.orientation.w == 1.0
        assert m.color.a > 0 and m.scale.x > 0
    assert by_ns["base"].type == Marker.LINE_STRIP and by_ns["motors"].type == Marker.SPHERE_LIST
    assert by_ns["active_links"].type == Marker.LINE_LIST


def test_marker_array_is_reused_and_refilled():
    msg = MarkerArray()
    specs = mechanism_markers(mechanism_geometry(PARAMS, POSES[0]))
    fill_marker_array(msg, specs, 0)
    first = msg.markers[0]
    fill_marker_array(msg, mechanism_markers(mechanism_geometry(PARAMS, POSES[1])), 10)
    assert msg.markers[0] is first
    assert np.max(np.abs(_xy(msg.markers[5])[:3] - kin.platform_joints(PARAMS, POSES[1]))) < TOL
    fill_marker_array(msg, specs + [path_marker("actual_path", [[0, 0], [1, 1]])], 20)
    assert len(msg.markers) == 7 and msg.markers[-1].ns == "actual_path"


def test_trail_keeps_the_last_points():
    trail = Trail(3)
    assert trail.points().shape == (0, 2)
    for k in range(5):
        trail.append((k, -k))
    assert len(trail) == 3
    assert trail.points().tolist() == [[2, -2], [3, -3], [4, -4]]
    with pytest.raises(ValueError):
        Trail(0)


@pytest.mark.parametrize("phi", [0.0, 1.0, -1.9635, math.pi])
def test_pose_stamped_rotates_about_z(phi):
    msg = fill_pose_stamped(PoseStamped(), [0.5, 0.3, phi], 2_000_000_001)
    q = msg.pose.orientation
    assert (q.x, q.y) == (0.0, 0.0)
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-15)
    assert math.isclose(2.0 * math.atan2(q.z, q.w), phi, abs_tol=1e-15)
    assert (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) == (0.5, 0.3, 0.0)
    assert msg.header.frame_id == "world" and msg_stamp_ns(msg.header.stamp) == 2_000_000_001
    assert planar_quaternion(phi) == (q.x, q.y, q.z, q.w)
