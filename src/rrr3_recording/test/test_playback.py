"""The replay schedule without ROS (rrr3_recording.playback): due wall offsets under rate and
start_offset, the topic filter, loop rounds, the bag time /clock carries, the QoS mapping from the
recorded offered profiles, and the refusals (missing bag, unknown topic, offset past the end).

Bags are written here with rosbags (MCAP and sqlite3), no ROS graph."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rrr3_recording.bag_io import ROSBAG2_VERSION
from rrr3_recording.errors import BagReadError
from rrr3_recording.playback import (
    DEFAULT_DEPTH,
    MIN_LOOP_SPAN_NS,
    Playback,
    QosSpec,
    qos_spec,
    write_tiny_bag,
)

STORE = get_typestore(Stores.ROS2_JAZZY)
STRING = STORE.types["std_msgs/msg/String"]
INF = QosTime(9223372036, 854775807)
T0 = 5_000_000_000
#: (topic, receive time offset from T0 [ns], text): two topics interleaved, unevenly spaced
MESSAGES = [("/a", 0, "a0"), ("/b", 3_000_000, "b0"), ("/a", 10_000_000, "a1"),
            ("/a", 25_000_000, "a2"), ("/b", 40_000_000, "b1"), ("/a", 100_000_000, "a3")]


def _qos(durability=QosDurability.VOLATILE, depth=10, reliability=QosReliability.RELIABLE,
         history=QosHistory.KEEP_LAST, deadline=INF) -> Qos:
    return Qos(history, depth, reliability, durability, deadline, INF, QosLiveliness.AUTOMATIC,
               INF, False)


def _bag(path: Path, storage: str = "mcap") -> Path:
    w = Writer(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin[storage.upper()])
    w.open()
    conns = {"/a": w.add_connection("/a", STRING.__msgtype__, typestore=STORE,
                                    offered_qos_profiles=[_qos()]),
             "/b": w.add_connection("/b", STRING.__msgtype__, typestore=STORE,
                                    offered_qos_profiles=[_qos(QosDurability.TRANSIENT_LOCAL,
                                                               1)])}
    for topic, dt, text in MESSAGES:
        w.write(conns[topic], T0 + dt, STORE.serialize_cdr(STRING(data=text), STRING.__msgtype__))
    w.close()
    return path


def _text(data: bytes) -> str:
    msg: Any = STORE.deserialize_cdr(data, STRING.__msgtype__)
    return str(msg.data)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_every_message_in_order_at_its_receive_offset(tmp_path, storage):
    with Playback(_bag(tmp_path / "bag", storage)) as pb:
        got = [(d.topic, d.offset_ns, _text(d.data), d.bag_ns) for d in pb.events()]
        assert pb.count == len(MESSAGES)
        assert pb.start_ns == T0 and pb.bag_end_ns == T0 + 100_000_000
        assert sorted(pb.topics) == ["/a", "/b"]
        assert pb.topics["/a"].count == 4 and pb.topics["/b"].count == 2
    assert got == [(t, dt, text, T0 + dt) for t, dt, text in MESSAGES]


@pytest.mark.parametrize("rate", [0.5, 2.0, 3.0])
def test_rate_divides_the_intervals(tmp_path, rate):
    with Playback(_bag(tmp_path / "bag"), rate=rate) as pb:
        offsets = [d.offset_ns for d in pb.events()]
        assert offsets == [round(dt / rate) for _, dt, _ in MESSAGES]
        # /clock: the bag time at a wall offset is start + offset x rate, held at the end
        assert pb.bag_time(0) == T0
        assert pb.bag_time(10_000_000) == T0 + round(10_000_000 * rate)
        assert pb.bag_time(10**12) == T0 + 100_000_000


def test_start_offset_skips_the_earlier_messages_and_starts_the_clock_there(tmp_path):
    with Playback(_bag(tmp_path / "bag"), start_offset=0.01) as pb:
        got = [(d.topic, d.offset_ns, _text(d.data)) for d in pb.events()]
        assert pb.start_ns == T0 + 10_000_000 and pb.count == 4
        assert pb.bag_time(0) == T0 + 10_000_000
    assert got == [(t, dt - 10_000_000, text) for t, dt, text in MESSAGES if dt >= 10_000_000]


def test_topics_filter_relative_names_and_exclude(tmp_path):
    bag = _bag(tmp_path / "bag")
    with Playback(bag, topics=["b"]) as pb:
        assert list(pb.topics) == ["/b"]
        assert [(_text(d.data), d.offset_ns) for d in pb.events()] == [("b0", 3_000_000),
                                                                       ("b1", 40_000_000)]
    with Playback(bag, exclude=["/a"]) as pb:
        assert list(pb.topics) == ["/b"] and pb.count == 2
        assert pb.bag_topics == ["/a", "/b"]
    with pytest.raises(BagReadError, match=r"\['/c'\] not in .*its topics: /a, /b"):
        Playback(bag, topics=["/a", "/c"])


def test_loop_repeats_the_rounds_one_span_apart(tmp_path):
    with Playback(_bag(tmp_path / "bag"), start_offset=0.01, loop=True, rate=2.0) as pb:
        span = 90_000_000
        assert pb.span_ns == span and pb.round_ns == span // 2
        events = pb.events()
        first = [next(events) for _ in range(3 * pb.count)]
        one = [(d.topic, d.offset_ns, d.data) for d in first[:pb.count]]
        for k in (1, 2):
            rnd = first[k * pb.count:(k + 1) * pb.count]
            assert {d.round for d in rnd} == {k}
            assert [(d.topic, d.offset_ns - k * span // 2, d.data) for d in rnd] == one
        # the clock wraps back to the start in each round
        assert pb.bag_time(span // 2 + 5_000_000) == pb.start_ns + 10_000_000


def test_a_one_message_bag_loops_with_a_minimum_round(tmp_path):
    bag = write_tiny_bag(tmp_path / "bag", messages=1)
    with Playback(bag, loop=True, topics=["/smoke"]) as pb:
        assert pb.span_ns == MIN_LOOP_SPAN_NS
        events = pb.events()
        assert [next(events).offset_ns for _ in range(3)] == [0, MIN_LOOP_SPAN_NS,
                                                              2 * MIN_LOOP_SPAN_NS]


def test_the_recorded_qos_is_kept(tmp_path):
    with Playback(_bag(tmp_path / "bag")) as pb:
        a, b = pb.topics["/a"].qos, pb.topics["/b"].qos
    assert (a.reliability, a.durability, a.history, a.depth) == ("reliable", "volatile",
                                                                 "keep_last", 10)
    assert (b.durability, b.depth, b.adapted) == ("transient_local", 1, False)
    assert a.deadline_ns is None and a.liveliness == "automatic"


def test_qos_mapping_of_differing_unknown_and_missing_profiles():
    # what Fast DDS reports for a publisher of another participant: history unknown, depth 0
    unknown = qos_spec([_qos(QosDurability.TRANSIENT_LOCAL, 0, history=QosHistory.UNKNOWN)])
    assert (unknown.history, unknown.depth, unknown.durability) == ("keep_last", DEFAULT_DEPTH,
                                                                    "transient_local")
    mixed = qos_spec([_qos(QosDurability.TRANSIENT_LOCAL, 5),
                      _qos(QosDurability.VOLATILE, 20, QosReliability.BEST_EFFORT)])
    assert (mixed.reliability, mixed.durability, mixed.depth, mixed.adapted) == (
        "best_effort", "volatile", 20, True)
    assert qos_spec([]) == QosSpec(adapted=True)
    timed = qos_spec([_qos(deadline=QosTime(0, 5_000_000))])
    assert timed.deadline_ns == 5_000_000
    assert qos_spec([_qos(history=QosHistory.KEEP_ALL)]).history == "keep_all"


def test_refusals_name_the_problem(tmp_path):
    with pytest.raises(BagReadError, match="is not a rosbag2 bag"):
        Playback(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagReadError, match="no metadata.yaml"):
        Playback(tmp_path / "empty")
    bag = _bag(tmp_path / "bag")
    with pytest.raises(BagReadError, match="start_offset 0.5 s is past the end"):
        Playback(bag, start_offset=0.5)
    with pytest.raises(BagReadError, match="rate must be finite and > 0"):
        Playback(bag, rate=0.0)
    with pytest.raises(BagReadError, match="nothing to play"):
        Playback(bag, exclude=["/a", "/b"])


def test_tiny_bag_is_playable(tmp_path):
    with Playback(write_tiny_bag(tmp_path / "bag")) as pb:
        assert pb.count == 11
        assert pb.topics["/smoke_latched"].qos.durability == "transient_local"
        assert [d.offset_ns for d in pb.events()][-1] == 90_000_000
