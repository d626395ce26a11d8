"""rrr3_recording.batches.SetpointWindows: the trajectory's setpoint windows expanded into the
per-step CartesianSetpoint messages its stream publishes for the same grid points (made by the
trajectory core both ways: rrr3_control.setpoint_window.planned_motion for the windows, the
stream's ``trajectory.setpoint(t_j)`` + fill_setpoint_msg for the messages, serialized by rclpy);
stamps written already (a repeated window, the stream beside the windows) left out and counted;
a garbled window refused with BatchError and counted; the expansion written by BagRecording
covers every step of /setpoint.
"""
from __future__ import annotations

from array import array

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from rrr3_common.stamps import stamp_ns
from rrr3_control.conversions import fill_setpoint_msg
from rrr3_control.setpoint_window import GridSchedule, planned_motion
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_msgs.msg import CartesianSetpoint
from rrr3_recording.bag_io import fallback_typestore, read_messages
from rrr3_recording.batches import (
    SETPOINT_TYPE,
    WINDOW_TYPE,
    BatchError,
    SetpointWindows,
)
from rrr3_recording.recording import BagRecording

STORE = fallback_typestore()
T = STORE.types
PERIOD = 0.001


@pytest.fixture(scope="module")
def trajectory() -> ButterflyTrajectory:
    return ButterflyTrajectory(load_trajectory_params())


def _window(trajectory: ButterflyTrajectory, first: int, last: int, made_ns: int = 0,
            **garble) -> bytes:
    """A CartesianSetpointWindow of grid points first..last as the trajectory node fills it."""
    times, pose, vel, acc = planned_motion(trajectory, first, last, PERIOD)
    fields = {"stamp_ns": np.array([stamp_ns(t) for t in times], dtype=np.int64),
              "pose": pose.reshape(-1), "velocity": vel.reshape(-1),
              "acceleration": acc.reshape(-1), **garble}
    msg = T[WINDOW_TYPE](header=T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=made_ns // 10**9, nanosec=made_ns % 10**9),
        frame_id=""), **fields)
    return bytes(STORE.serialize_cdr(msg, WINDOW_TYPE))


def _stream(trajectory: ButterflyTrajectory, j: int) -> bytes:
    """The stream's message of grid point j, as the trajectory node publishes it (rclpy CDR)."""
    msg = CartesianSetpoint()
    tj = j * PERIOD
    fill_setpoint_msg(msg, trajectory.setpoint(tj), stamp_ns(tj))
    return bytes(serialize_message(msg))


def _fields(data: bytes) -> tuple:
    m = STORE.deserialize_cdr(data, SETPOINT_TYPE)
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id,
            np.asarray(m.pose).tobytes(), np.asarray(m.velocity).tobytes(),
            np.asarray(m.acceleration).tobytes())


def test_windows_give_the_streams_setpoints_bit_for_bit(trajectory):
    """Consecutive windows as the trajectory's schedule cuts them (0.3 s ahead, one every
    0.1 s): one setpoint per grid point, each equal in every field (bitwise) to the stream's
    message of the same grid point, and equal in bytes to its rosbags serialization."""
    sched = GridSchedule(PERIOD, 0.3, 1.0)
    windows = SetpointWindows(STORE)
    out = []
    for k, t in enumerate((0.0, 0.1, 0.2, 0.3)):
        adv = sched.advance(t)
        out += windows.expand(_window(trajectory, adv.first, adv.last), recv_ns=1000 + k)
    assert len(out) == 601 and windows.messages == 601 and windows.received == 4
    assert windows.repeated == 0 and windows.garbled == 0
    assert {e.topic for e in out} == {"/setpoint"} and {e.msgtype for e in out} == {SETPOINT_TYPE}
    for j, e in enumerate(out):
        stream = _stream(trajectory, j)
        assert _fields(e.data) == _fields(stream), j
        again = STORE.serialize_cdr(STORE.deserialize_cdr(stream, SETPOINT_TYPE), SETPOINT_TYPE)
        assert e.data == bytes(again), j
    logs = [e.log_ns for e in out]
    assert logs[0] == 1000 and all(b > a for a, b in zip(logs, logs[1:], strict=False))


def test_stamps_written_already_are_left_out_and_counted(trajectory):
    windows = SetpointWindows(STORE, lambda t: "/cell/" + t)
    assert windows.topic == "/cell/setpoint" and windows.window_topic == "/cell/setpoint/window"
    assert len(windows.expand(_window(trajectory, 0, 99), 1)) == 100
    assert windows.expand(_window(trajectory, 0, 99), 2) == []        # the same window again
    assert windows.repeated == 100
    # the stream beside the windows: its stamps are the windows' (not written), then beyond them
    assert [windows.take_stream(_stream(trajectory, j)) for j in (5, 99, 100, 101, 101)] == [
        False, False, True, True, False]
    part = windows.expand(_window(trajectory, 100, 150), 3)              # overlaps the stream
    assert [STORE.deserialize_cdr(e.data, SETPOINT_TYPE).header.stamp.nanosec for e in part] == [
        stamp_ns(j * PERIOD) for j in range(102, 151)]
    assert windows.repeated == 100 + 3 + 2 and windows.messages == 149
    assert windows.summary() == {"received": 3, "garbled": 0, "lost": 0, "messages": 149,
                                 "repeated": 105}


@pytest.mark.parametrize("garble", [
    "cdr", "short_pose", "long_acceleration", "unordered"])
def test_a_garbled_window_is_refused_and_counted(trajectory, garble):
    windows = SetpointWindows(STORE)
    if garble == "cdr":
        data = _window(trajectory, 0, 9)[:40]
    elif garble == "short_pose":
        data = _window(trajectory, 0, 9, pose=np.zeros(29))
    elif garble == "long_acceleration":
        data = _window(trajectory, 0, 9, acceleration=np.zeros(33))
    else:
        data = _window(trajectory, 0, 9, stamp_ns=np.array(
            [stamp_ns(j * PERIOD) for j in (0, 1, 2, 3, 5, 4, 6, 7, 8, 9)], dtype=np.int64))
    with pytest.raises(BatchError, match="garbled window"):
        windows.expand(data, 1)
    assert windows.garbled == 1 and windows.received == 0 and windows.last_stamp is None
    assert len(windows.expand(_window(trajectory, 0, 9), 2)) == 10    # the next one is written


def test_the_expanded_windows_cover_every_step_of_setpoint_in_a_bag(trajectory, tmp_path):
    bag = BagRecording(tmp_path / "bag", "mcap", False, 0.0)
    bag.add_topic("/setpoint", SETPOINT_TYPE)
    bag.connect("/setpoint", SETPOINT_TYPE)
    windows = SetpointWindows(STORE)
    for k, (first, last) in enumerate(((0, 299), (300, 399), (400, 499))):
        for e in windows.expand(_window(trajectory, first, last), 10 * k):
            assert bag.write(e.topic, e.log_ns, e.data) == []
    # dt is learnt from a message with a step field (the simulator's); then the stamps place
    state = T["rrr3_msgs/msg/ActuatorState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=0, nanosec=1_000_000), frame_id=""), step=1, session=1,
        position=np.zeros(3), velocity=np.zeros(3), acceleration=np.zeros(3), effort=np.zeros(3))
    bag.add_topic("/actuators/state", "rrr3_msgs/msg/ActuatorState")
    bag.connect("/actuators/state", "rrr3_msgs/msg/ActuatorState")
    bag.write("/actuators/state", 100, bytes(STORE.serialize_cdr(
        state, "rrr3_msgs/msg/ActuatorState")))
    cov = bag.coverage.summary()["topics"]["/setpoint"]
    assert cov["missing"] == 0 and cov["highest"] == 499 and cov["count"] == 500
    bag.finalise()
    msgs = read_messages(tmp_path / "bag", ["/setpoint"])["/setpoint"]
    assert [m.header.stamp.nanosec for _log, m in msgs] == [
        stamp_ns(j * PERIOD) for j in range(500)]


def test_flat_arrays_as_rclpy_gives_them_are_read_too(trajectory):
    """rclpy fills the window's arrays with array('q') / array('d'): rosbags reads the CDR the
    same whatever the writer, so the bytes of such a window expand as any other."""
    times, pose, vel, acc = planned_motion(trajectory, 0, 4, PERIOD)
    from rrr3_msgs.msg import CartesianSetpointWindow

    m = CartesianSetpointWindow()
    m.stamp_ns = array("q", [stamp_ns(t) for t in times])
    m.pose = array("d", pose.tobytes())
    m.velocity = array("d", vel.tobytes())
    m.acceleration = array("d", acc.tobytes())
    out = SetpointWindows(STORE).expand(bytes(serialize_message(m)), 1)
    assert [_fields(e.data) for e in out] == [_fields(_stream(trajectory, j)) for j in range(5)]
