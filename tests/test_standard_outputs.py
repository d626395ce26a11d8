"""The standard-type topics for viewers in a recorded bag, read back with rosbags.

One short recorded run of the one-process cell (demo scenario, lockstep). The bag carries
/robot_markers, /platform/pose, /setpoint/pose and /diagnostics with type hashes equal to the
installed packages' (and to rosbags' own from the stored definition); the marker points are the
mechanism of rrr3_model at the recorded pose and measured angles (1e-12); the poses equal the
ground truth and the setpoints of the same stamp; /joint_states is complete. A second run with a
provoked fault (plant torque limit 2 N m against a 20 N m disturbance) shows the levels.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus

from rrr3_bringup.cell import run_cell
from rrr3_common.diagnostics import ERROR, OK, WARN
from rrr3_common.stamps import msg_stamp_ns
from rrr3_model import kinematics as kin
from rrr3_model.geometry import mechanism_geometry
from rrr3_model.params import load_robot_params
from rrr3_model.urdf import robot_urdf
from rrr3_recording.bag_io import (
    CELL_TOPICS,
    message_definition,
    read_messages,
    type_description_hash,
)
from rrr3_study.scenario import resolve_scenario, scenario_trajectory

# one xdist worker runs this module: its tests share the module fixtures ``bag`` and ``msgs``
# (one recorded cell run)
pytestmark = pytest.mark.xdist_group("standard_outputs")

NEW_TOPICS = {"/robot_markers": "visualization_msgs/msg/MarkerArray",
              "/platform/pose": "geometry_msgs/msg/PoseStamped",
              "/setpoint/pose": "geometry_msgs/msg/PoseStamped",
              "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
              "/robot_description": "std_msgs/msg/String"}
DURATION = 0.4
DIAG = {"diagnostics_rate": 10.0}   # 10 reports in 1 s of simulation (default 1 Hz)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    sc = dataclasses.replace(resolve_scenario("demo"), duration=DURATION, name="standard_outputs")
    out = tmp_path_factory.mktemp("std")
    res = run_cell(sc, output_dir=out, record=True, simulator_parameters=DIAG,
                   controller_parameters=DIAG)
    assert res.steps == int(round(DURATION / 1e-3))
    return res.bag, sc


@pytest.fixture(scope="module")
def msgs(bag):
    return read_messages(bag[0])


def _by_stamp(items) -> dict[int, Any]:
    return {msg_stamp_ns(m.header.stamp): m for _, m in items}


def test_the_new_topics_are_recorded_by_default_with_the_installed_type_hashes(bag, msgs):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    assert all(CELL_TOPICS[t] == typ for t, typ in NEW_TOPICS.items())
    meta = yaml.safe_load((Path(bag[0]) / "metadata.yaml").read_text())
    meta = meta["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    for name, typ in NEW_TOPICS.items():
        tm = topics[name]["topic_metadata"]
        assert tm["type"] == typ and topics[name]["message_count"] > 0
        assert tm["type_description_hash"] == type_description_hash(typ)
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(message_definition(typ), typ))
        assert store.hash_rihs01(typ) == tm["type_description_hash"]
        assert len(msgs[name]) == topics[name]["message_count"]


def test_marker_points_are_the_model_mechanism_at_the_recorded_state(msgs):
    robot = load_robot_params()
    truth = _by_stamp(msgs["/platform/state"])
    sensors = _by_stamp(msgs["/actuators/state"])
    mech = [(ns, m) for _, arr in msgs["/robot_markers"] for m in arr.markers
            for ns in [msg_stamp_ns(m.header.stamp)] if m.ns != "desired_path"]
    stamps = sorted({ns for ns, _ in mech})
    assert len(stamps) >= int(DURATION * 30)                   # ~30 Hz of simulation time
    assert np.all(np.diff(stamps) == 33_000_000)               # round(1 / (30 Hz * 1 ms)) steps
    checked = 0
    for ns, m in mech:
        assert m.header.frame_id == "world"
        pts = np.array([[p.x, p.y] for p in m.points])
        assert all(p.z == 0.0 for p in m.points)
        pose = np.array(truth[ns].pose)
        g = mechanism_geometry(robot, pose, np.array(sensors[ns].position))
        o, e, p = g.motors, g.elbows, g.platform_joints
        expected = {"base": o[[0, 1, 2, 0]], "motors": o,
                    "active_links": np.stack([o, e], 1).reshape(-1, 2),
                    "passive_links": np.stack([e, p], 1).reshape(-1, 2),
                    "joints": np.vstack([e, p]), "platform": p[[0, 1, 2, 0]]}
        if m.ns in expected:
            assert np.max(np.abs(pts - expected[m.ns])) < 1e-12, m.ns
            checked += 1
        if m.ns == "passive_links":  # the measured angles and the pose close the loops
            seg = pts.reshape(3, 2, 2)
            assert np.max(np.abs(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) - robot.l2)) < 1e-9
            assert np.max(np.abs(p - kin.platform_joints(robot, pose))) < 1e-12
        if m.ns == "actual_path":    # every 3rd marker message's pose (marker_trail_decimation)
            i = stamps.index(ns)
            want = np.array([truth[k].pose[:2] for k in stamps[0:i + 1:3]])
            assert pts.shape == want.shape and np.max(np.abs(pts - want)) < 1e-12
    assert checked == 6 * len(stamps)


def test_the_desired_path_marker_is_the_whole_path(bag, msgs):
    traj = scenario_trajectory(bag[1])
    paths = [m for _, arr in msgs["/robot_markers"] for m in arr.markers if m.ns == "desired_path"]
    assert paths, "no desired_path marker recorded"
    pts = np.array([[p.x, p.y] for p in paths[0].points])
    t = np.linspace(0.0, traj.params.duration, len(pts))
    want = np.array([traj.setpoint(ti).pose[:2] for ti in t])
    assert len(pts) >= 100 and np.max(np.abs(pts - want)) < 1e-12


def test_poses_equal_the_ground_truth_and_the_setpoints(msgs):
    truth = _by_stamp(msgs["/platform/state"])
    setpoints = _by_stamp(msgs["/setpoint"])
    for topic, ref in (("/platform/pose", truth), ("/setpoint/pose", setpoints)):
        poses = msgs[topic]
        assert len(poses) >= int(DURATION * 30)
        for _, m in poses:
            ns = msg_stamp_ns(m.header.stamp)
            x, y, phi = ref[ns].pose
            q = m.pose.orientation
            assert m.header.frame_id == "world"
            assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (x, y, 0.0)
            assert abs(2.0 * np.arctan2(q.z, q.w) - phi) < 1e-12


def test_the_bag_holds_the_robot_description_once(msgs):
    """Published once at the simulator's start, transient local: the recorder gets that one."""
    (only,) = msgs["/robot_description"]
    assert only[1].data == robot_urdf(load_robot_params())


def test_joint_states_carry_positions_velocities_efforts(msgs):
    sensors = _by_stamp(msgs["/actuators/state"])
    states = msgs["/joint_states"]
    assert states
    for _, m in states:
        ns = msg_stamp_ns(m.header.stamp)
        assert m.header.frame_id == "world"
        assert len(m.name) == len(m.position) == len(m.velocity) == len(m.effort) == 9
        assert np.all(np.isfinite(m.velocity))
        s = sensors.get(ns)
        if s is None:   # the final state (t = duration) is not a sample: no /actuators/state
            assert ns == int(round(DURATION * 1e9))
            continue
        assert list(m.position[:3]) == list(s.position)
        assert list(m.velocity[:3]) == list(s.velocity)
        assert list(m.effort[:3]) == list(s.effort) and list(m.effort[3:]) == [0.0] * 6


def _levels(msgs, node: str) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for _, arr in msgs["/diagnostics"]:
        for st in arr.status:
            if st.name.startswith(node + ": "):
                out.setdefault(st.name.split(": ", 1)[1], []).append(int(st.level))
    return out


def test_diagnostics_of_a_healthy_run_are_ok(msgs):
    sim, ctl = _levels(msgs, "simulator"), _levels(msgs, "controller")
    assert set(sim) == {"timing", "inputs", "saturation", "singularity", "run"}
    assert set(ctl) == {"timing", "inputs", "saturation", "singularity", "mode"}
    assert len(sim["timing"]) >= int(DURATION * 10)          # 10 Hz of simulation time + the end
    assert len(ctl["timing"]) >= int(DURATION * 10) - 1
    for levels in list(sim.values()) + list(ctl.values()):
        assert set(levels) == {OK}


def test_diagnostics_under_a_provoked_fault(tmp_path):
    """The plant's torque limit 2 N m against the paper's 20 N m disturbance: every step clips."""
    sc = dataclasses.replace(resolve_scenario("demo"), duration=0.3, name="saturating")
    res = run_cell(sc, output_dir=tmp_path, record=True,
                   simulator_parameters={**DIAG, "torque_limit": [2.0, 2.0, 2.0],
                                         "diagnostics_saturated_steps": [1, 50]},
                   controller_parameters={**DIAG, "diagnostics_singularity_margin": [0.9, 0.05]})
    assert res.simulator_status["saturated_steps"] > 100
    assert res.bag is not None
    msgs = read_messages(res.bag, ["/diagnostics"])
    sim, ctl = _levels(msgs, "simulator"), _levels(msgs, "controller")
    assert ERROR in sim["saturation"][1:]                       # > 50 clipped steps per 0.1 s
    assert set(sim["timing"]) == set(sim["inputs"]) == {OK}     # nothing else is wrong
    assert set(ctl["singularity"]) == {WARN}                    # margin ~0.66 < 0.9, > 0.05
    texts = [st.message for _, a in msgs["/diagnostics"] for st in a.status
             if st.name == "simulator: saturation" and int(st.level) == ERROR]
    assert texts and texts[0].startswith("saturated_steps +")


def test_report_animates_the_recorded_bag(bag, tmp_path):
    """``report BAG -o OUT --ros-args -p animation:=true``: OUT/animation.gif, one frame per
    1/20 s of the run, the figures and metrics as without it."""
    from PIL import Image

    from rrr3_bringup.report import main
    from rrr3_recording.bag_io import read_run
    from rrr3_study.animation import frame_indices

    out = tmp_path / "report"
    assert main(["report", str(bag[0]), "-o", str(out), "--ros-args", "-p", "animation:=true"]) == 0
    gif = out / "animation.gif"
    assert (out / "metrics.json").is_file() and (out / "path.png").is_file()
    with Image.open(gif) as im:
        assert getattr(im, "n_frames", 1) == len(frame_indices(read_run(bag[0]).t, 20.0)) == 9
    assert main(["report", str(bag[0]), "-o", str(tmp_path / "plain")]) == 0
    assert not (tmp_path / "plain" / "animation.gif").exists()


def test_realtime_silent_controller_gives_timing_error_with_the_watchdog():
    """Node level: the simulator in realtime, a controller that answers the first 40 samples and
    falls silent: /diagnostics 'simulator: timing' goes ERROR (watchdog tripped, every step
    without a fresh command), inputs stay OK, and the run's end is reported ('done')."""
    import time

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rrr3_msgs.msg import ActuatorState, TorqueCommand
    from rrr3_sim.simulator_node import SimulatorNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    nodes = []
    try:
        sim = SimulatorNode(context=ctx, parameter_overrides=[
            Parameter("timing", value="realtime"), Parameter("duration", value=0.4),
            Parameter("watchdog_timeout", value=0.02), Parameter("diagnostics_rate", value=10.0)])
        fake = Node("fake_controller", context=ctx)
        nodes += [sim, fake]
        pub = fake.create_publisher(TorqueCommand, "/actuators/command", 10)
        got: list[DiagnosticArray] = []
        fake.create_subscription(DiagnosticArray, "/diagnostics", got.append, 100)

        def answer(msg):
            if msg.step < 40:
                cmd = TorqueCommand(step=msg.step, session=msg.session, effort=[0.0, 0.0, 0.0])
                cmd.header.stamp = msg.header.stamp
                pub.publish(cmd)

        fake.create_subscription(ActuatorState, "/actuators/state", answer, 10)
        exe = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            exe.add_node(n)
        deadline = time.monotonic() + 60.0
        while not (sim.stopped and any(_run_state(a) == "done" for a in got)):
            assert time.monotonic() < deadline, "the realtime run did not end within 60 s"
            exe.spin_once(timeout_sec=0.02)
        assert sim.done and sim.watchdog_tripped
        timing = [st for a in got for st in a.status if st.name == "simulator: timing"]
        errors = [st for st in timing if st.level == DiagnosticStatus.ERROR]
        assert errors, [st.message for st in timing]
        assert any({kv.key: kv.value for kv in st.values}["watchdog_tripped"] == "true"
                   for st in errors)
        assert any("missed_commands +" in st.message for st in errors)
        inputs = [st for a in got for st in a.status if st.name == "simulator: inputs"]
        assert inputs and all(st.level == DiagnosticStatus.OK for st in inputs)
        exe.shutdown(timeout_sec=1.0)
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _run_state(arr) -> str:
    for st in arr.status:
        if st.name == "simulator: run":
            return {kv.key: kv.value for kv in st.values}["state"]
    return ""
