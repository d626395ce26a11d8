"""The generated URDF (rrr3_model.urdf) against the model's kinematics, read by an independent URDF
library (yourdfpy, test-only): at poses along the butterfly its forward kinematics, driven by the
model's nine joint angles (the simulator's /joint_states), puts every joint, every link direction
and the platform where rrr3_model.kinematics does, and the cut ends of legs 2 and 3 on the
platform (the loops close)."""
from __future__ import annotations

import io
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yourdfpy

from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_model import kinematics as kin
from rrr3_model.params import load_robot_params
from rrr3_model.urdf import JOINT_NAMES, PLATFORM_FRAME, WORLD_FRAME, robot_urdf
from rrr3_sim.simulator_node import JOINT_NAMES as SIM_JOINT_NAMES

TOL = 1e-12


def load(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def butterfly_poses(robot, n: int = 25) -> np.ndarray:
    traj = ButterflyTrajectory(load_trajectory_params(robot_params=robot))
    return traj.sample(np.linspace(0.0, traj.duration, n)).pose


def frame(model: yourdfpy.URDF, link: str) -> tuple[np.ndarray, float]:
    """(x, y) and yaw of link in world; asserts the frame stays in the plane (z 0, z axis up)."""
    T = model.get_transform(link, WORLD_FRAME)
    assert abs(T[2, 3]) < TOL and np.allclose(T[:3, 2], (0.0, 0.0, 1.0), atol=TOL, rtol=0)
    return T[:2, 3], float(np.arctan2(T[1, 0], T[0, 0]))


def angle_diff(a: float, b: float) -> float:
    return float(abs(kin.wrap_angle(a - b)))


def test_joint_names_are_the_simulators():
    assert JOINT_NAMES == SIM_JOINT_NAMES
    model = load(robot_urdf())
    movable = [j.name for j in model.robot.joints if j.type != "fixed"]
    assert sorted(movable) == sorted(JOINT_NAMES)
    assert all(np.array_equal(model.joint_map[n].axis, (0, 0, 1)) for n in JOINT_NAMES)
    assert model.base_link == WORLD_FRAME


@pytest.mark.parametrize("overrides", [{}, {"l1": 0.35, "l2": 0.65, "l3": 0.3,
                                            "base_x": (0.0, 1.1, 0.45)}])
def test_forward_kinematics_equals_the_models(overrides):
    robot = load_robot_params(**overrides)
    model = load(robot_urdf(robot))
    poses = butterfly_poses(robot)
    worst = 0.0
    for pose in poses:
        q9 = kin.joint_angles(robot, pose)
        theta = kin.inverse_kinematics(robot, pose)
        np.testing.assert_array_equal(q9[:3], theta)
        model.update_cfg(dict(zip(JOINT_NAMES, q9, strict=True)))
        E, P = kin.elbows(robot, theta), kin.platform_joints(robot, pose)
        for i in range(3):
            n = i + 1
            o, th = frame(model, f"active_link_{n}")  # the motor joint, link 1 along theta_i
            e, a = frame(model, f"passive_link_{n}")  # the elbow joint, link 2 along E_i -> P_i
            pj, ray = frame(model, f"platform_ray_{n}")  # the platform joint, ray along phi_i
            link2 = np.arctan2(*(P[i] - E[i])[::-1])
            errs = [np.abs(o - robot.base_positions[i]).max(), angle_diff(th, theta[i]),
                    np.abs(e - E[i]).max(), angle_diff(a, link2), np.abs(pj - P[i]).max(),
                    angle_diff(ray, pose[2] + robot.platform_joint_offsets[i])]
            worst = max(worst, *errs)
            assert max(errs) < TOL, (pose, n, errs)
        ends = [PLATFORM_FRAME, "platform_cut_2", "platform_cut_3"]
        for end in ends:  # the platform on leg 1 and the cut ends of legs 2, 3
            c, phi = frame(model, end)
            err = max(np.abs(c - pose[:2]).max(), angle_diff(phi, pose[2]))
            worst = max(worst, err)
            assert err < TOL, (pose, end, err)
    assert len(poses) == 25 and worst < TOL


def test_a_pose_off_the_joint_angles_is_seen():
    """The comparison can fail: an active angle 1e-9 off moves the platform off the model's."""
    robot = load_robot_params()
    model = load(robot_urdf(robot))
    pose = butterfly_poses(robot, 3)[1]
    q9 = kin.joint_angles(robot, pose)
    q9[0] += 1e-9
    model.update_cfg(dict(zip(JOINT_NAMES, q9, strict=True)))
    c, _ = frame(model, PLATFORM_FRAME)
    assert np.abs(c - pose[:2]).max() > 1e-10


def test_the_parameters_are_written_exactly():
    robot = load_robot_params()
    root = ET.fromstring(robot_urdf(robot))
    joints = {j.get("name"): j for j in root.iter("joint")}

    def origin(name: str) -> str:
        return str(joints[name].find("origin").get("xyz"))  # type: ignore[union-attr]

    assert [float(v) for v in origin("active_joint_3").split()] == [robot.base_x[2],
                                                                     robot.base_y[2], 0.0]
    assert origin("passive_joint_2") == f"{robot.l1!r} 0.0 0.0"


def test_the_command_line_writes_the_urdf():
    out = subprocess.run([sys.executable, "-m", "rrr3_model.urdf"], capture_output=True,
                         text=True, timeout=120, check=True).stdout
    assert out == robot_urdf()
