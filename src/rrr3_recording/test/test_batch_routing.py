"""rrr3_recording.batch_routing without ROS: which topics a batched recording subscribes to in
place of the per-step topics (the per-step topics added to the bag for coverage), the route of
each subscribed topic, the messages and notes a batch, a garbled batch, a sequence gap, a window
and a stream message give, the counters for the status and the bag's custom_data.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from rrr3_recording.bag_io import fallback_typestore, read_messages
from rrr3_recording.batch_routing import (
    BATCH,
    GARBLED_BATCH,
    GARBLED_WINDOW,
    LOST_BATCHES,
    PLAIN,
    STREAM,
    WINDOW,
    BatchRouting,
)
from rrr3_recording.batches import BATCH_KEY, SETPOINT_TYPE, WINDOW_TYPE
from rrr3_recording.recording import BagRecording

STORE = fallback_typestore()
T = STORE.types
CTL_BATCH = "rrr3_msgs/msg/ControllerStatusBatch"
STATUS = "rrr3_msgs/msg/ControllerStatus"


def _time(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _status(k: int):
    v = np.zeros(3)
    return T[STATUS](
        header=T["std_msgs/msg/Header"](stamp=_time(k * 1_000_000), frame_id=""), step=k,
        mode="flrac_afc", pose_error=v, velocity_error=v, disturbance_estimate=v, effort=v,
        saturated=False, near_singularity=False, singularity_margin=0.6, setpoint_stale=False,
        rejected_inputs=0, message="", rejected_samples=0, rejected_setpoints=0,
        stale_setpoints=0, setpoint_held=False, inertia_estimate=v)


def _ctl_batch(seq: int, steps: range) -> bytes:
    return bytes(STORE.serialize_cdr(T[CTL_BATCH](sequence=seq,
                                                  status=[_status(k) for k in steps]), CTL_BATCH))


def _window(stamps: list[int]) -> bytes:
    n = len(stamps)
    msg = T[WINDOW_TYPE](header=T["std_msgs/msg/Header"](stamp=_time(0), frame_id=""),
                         stamp_ns=np.array(stamps, dtype=np.int64),
                         pose=np.arange(3.0 * n), velocity=np.ones(3 * n),
                         acceleration=np.zeros(3 * n))
    return bytes(STORE.serialize_cdr(msg, WINDOW_TYPE))


def _setpoint(ns: int) -> bytes:
    msg = T[SETPOINT_TYPE](header=T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=""),
                           pose=np.zeros(3), velocity=np.zeros(3), acceleration=np.zeros(3))
    return bytes(STORE.serialize_cdr(msg, SETPOINT_TYPE))


@pytest.fixture
def bag(tmp_path):
    rec = BagRecording(tmp_path / "bag", "mcap", flush_period=0.0)
    yield rec
    rec.finalise()


def test_the_batched_topics_are_subscribed_through_their_batch_topics(bag):
    routing = BatchRouting(STORE, resolve=lambda t: "/cell2/" + t)
    wanted = {"/cell2/controller/status": STATUS, "/cell2/setpoint": SETPOINT_TYPE,
              "/rosout": None}
    got = routing.subscribed_instead(wanted, bag)
    assert got == {"/cell2/setpoint/window": WINDOW_TYPE, "/cell2/controller/batch": CTL_BATCH,
                   "/cell2/setpoint": SETPOINT_TYPE, "/rosout": None}
    # the per-step topic is followed for coverage under its own name, unsubscribed
    assert "/cell2/controller/status" in bag.coverage.trackers
    assert [routing.route_of(t) for t in got] == [WINDOW, BATCH, STREAM, PLAIN]
    assert routing.carried()["/cell2/controller/batch"] == ["/cell2/controller/status"]
    assert set(routing.batch_topics) == {"/cell2/simulator/batch", "/cell2/controller/batch"}
    assert routing.window_writer_of("/cell2/setpoint") == "/cell2/setpoint/window"
    assert routing.window_writer_of("/cell2/clock") is None


def test_discovered_topics_skip_what_a_batch_carries(bag):
    routing = BatchRouting(STORE)
    assert routing.discovered("/controller/status", (), bag) is False
    assert routing.discovered("/controller/batch", (), bag) is True
    assert "/controller/status" in bag.coverage.trackers
    assert routing.discovered("/setpoint/window", (), bag) is True
    assert "/setpoint" in bag.coverage.trackers
    assert routing.discovered("/rosout", (), bag) is True


def test_a_batch_gives_its_messages_a_gap_and_a_garbled_one_notes():
    routing = BatchRouting(STORE)
    items, notes = routing.messages(BATCH, "/controller/batch", CTL_BATCH,
                                    _ctl_batch(0, range(3)), 10**9)
    assert [i.topic for i in items] == ["/controller/status"] * 3 and notes == []
    assert [i.data for i in items] == [bytes(STORE.serialize_cdr(_status(k), STATUS))
                                       for k in range(3)]
    items, notes = routing.messages(BATCH, "/controller/batch", CTL_BATCH,
                                    _ctl_batch(3, range(9, 12)), 2 * 10**9)
    assert len(items) == 3
    assert [n.kind for n in notes] == [LOST_BATCHES] and "2 batches lost so far" in notes[0].text
    items, notes = routing.messages(BATCH, "/controller/batch", CTL_BATCH, b"\x00\x01junk", 3)
    assert items == [] and [n.kind for n in notes] == [GARBLED_BATCH]
    assert "1 garbled so far" in notes[0].text
    summary = routing.summary()
    assert summary["/controller/batch"] == {"received": 2, "garbled": 1, "lost": 2,
                                            "messages": 6}
    key, value = routing.custom_data()
    assert key == BATCH_KEY and json.loads(value) == summary


def test_windows_and_the_stream_write_each_stamp_once():
    routing = BatchRouting(STORE)
    items, notes = routing.messages(WINDOW, "/setpoint/window", WINDOW_TYPE,
                                    _window([0, 1_000_000, 2_000_000]), 5)
    assert [i.topic for i in items] == ["/setpoint"] * 3 and notes == []
    # the stream's message of a stamp a window brought: not written again
    assert routing.messages(STREAM, "/setpoint", SETPOINT_TYPE, _setpoint(1_000_000), 6) == (
        [], [])
    data = _setpoint(3_000_000)
    items, notes = routing.messages(STREAM, "/setpoint", SETPOINT_TYPE, data, 7)
    assert [(i.topic, i.msgtype, i.log_ns, i.data) for i in items] == [
        ("/setpoint", SETPOINT_TYPE, 7, data)]
    items, notes = routing.messages(WINDOW, "/setpoint/window", WINDOW_TYPE, b"bad", 8)
    assert items == [] and [n.kind for n in notes] == [GARBLED_WINDOW]
    assert routing.summary()["/setpoint/window"] == {"received": 1, "garbled": 1, "lost": 0,
                                                     "messages": 3, "repeated": 1}
    # a plain topic's payload is written as it is
    items, _ = routing.messages(PLAIN, "/rosout", "rcl_interfaces/msg/Log", b"abc", 9)
    assert [(i.topic, i.data) for i in items] == [("/rosout", b"abc")]


def test_routed_messages_are_what_the_bag_then_holds(tmp_path):
    bag = BagRecording(tmp_path / "bag", "mcap", flush_period=0.0)
    routing = BatchRouting(STORE)
    routing.subscribed_instead({"/controller/status": STATUS}, bag)
    items, _ = routing.messages(BATCH, "/controller/batch", CTL_BATCH, _ctl_batch(0, range(4)),
                                10**9)
    bag.connect("/controller/status", STATUS)
    for item in items:
        assert bag.write(item.topic, item.log_ns, item.data) == []
    bag.finalise()
    got = read_messages(tmp_path / "bag")["/controller/status"]
    assert [int(m.step) for _t, m in got] == [0, 1, 2, 3]
