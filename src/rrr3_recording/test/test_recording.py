"""The recorder's core without ROS (rrr3_recording.recording): a bag written from serialized
messages (connections, counts, live coverage, flush schedule, finalise with the coverage in
custom_data, a write error), the output refusal, the de-duplication of a subscription switch, the
topic list, the readiness check, the QoS adaptation and the status content. No rclpy: the
messages are serialized with rosbags' typestore, the publishers are plain stand-ins; one test
shows the module imports in an interpreter that has no rclpy.
"""
from __future__ import annotations

import errno
import json
import subprocess
import sys
from types import SimpleNamespace

import pytest
import yaml

from rrr3_recording.bag_io import fallback_typestore, read_messages, type_description_hash
from rrr3_recording.errors import BagWriteError, RecorderError
from rrr3_recording.recording import (
    COVERAGE_KEY,
    BagRecording,
    SwitchDedup,
    adapted_qos,
    ready_problems,
    status_summary,
    wanted_topics,
)

STORE = fallback_typestore()
CLOCK = "rosgraph_msgs/msg/Clock"
COMMAND = "rrr3_msgs/msg/TorqueCommand"
DT_NS = 1_000_000


def _clock(step: int) -> bytes:
    t = STORE.types["builtin_interfaces/msg/Time"](sec=0, nanosec=step * DT_NS)
    return bytes(STORE.serialize_cdr(STORE.types[CLOCK](clock=t), CLOCK))


def _command(step: int) -> bytes:
    import numpy as np

    t = STORE.types["builtin_interfaces/msg/Time"](sec=0, nanosec=step * DT_NS)
    header = STORE.types["std_msgs/msg/Header"](stamp=t, frame_id="")
    msg = STORE.types[COMMAND](header=header, step=step, session=7,
                               effort=np.array([1.0, 2.0, float(step)]))
    return bytes(STORE.serialize_cdr(msg, COMMAND))


class _Clock:
    """A settable wall clock for the flush schedule."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_bag_is_written_counted_and_finalised_with_its_live_coverage(tmp_path):
    bag = BagRecording(tmp_path / "bag", "mcap", flush_period=0.0)
    bag.add_topic("/clock", CLOCK)
    bag.add_topic("/actuators/command", COMMAND)
    bag.add_topic("/other", "std_msgs/msg/String")   # not per-step: written, not tracked
    gaps = []
    for k in [0, 1, 2, 5, 6]:          # steps 3, 4 missing on both topics
        for topic, data in (("/clock", _clock(k)), ("/actuators/command", _command(k))):
            if not bag.connected(topic):
                bag.connect(topic, CLOCK if topic == "/clock" else COMMAND)
            gaps += bag.write(topic, 10 * k, data)
    # /clock's steps are its stamps on the dt grid: buffered until dt is learnt from step 1 of
    # the command topic, then placed; its gap opens with step 5 like the command's
    assert [(g.topic, g.first, g.last) for g in gaps] == [("/clock", 3, 4),
                                                          ("/actuators/command", 3, 4)]
    assert gaps[1].gaps_seen == 2 and gaps[1].topic_missing == 2
    assert "steps 3..4 missing (2 messages; 1 gaps" in gaps[1].describe()
    assert bag.counts == {"/clock": 5, "/actuators/command": 5} and bag.total == 10
    summary = bag.coverage.summary()
    assert summary["period_ns"] == DT_NS and summary["gaps"] == 2 and summary["missing"] == 4
    assert bag.finalise() is None and bag.closed and bag.finalise() is None   # idempotent
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["message_count"] == 10 and info["version"] == 9
    assert json.loads(info["custom_data"][COVERAGE_KEY]) == json.loads(json.dumps(summary))
    msgs = read_messages(tmp_path / "bag")
    assert [m.step for _, m in msgs["/actuators/command"]] == [0, 1, 2, 5, 6]
    assert [t for t, _ in msgs["/clock"]] == [0, 10, 20, 50, 60]        # the receive stamps


def test_the_connection_has_the_definition_the_hash_and_the_offered_qos(tmp_path):
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(0, 0)
    offered = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  never, never, QosLiveliness.AUTOMATIC, never, False)
    bag = BagRecording(tmp_path / "bag", "sqlite3")
    bag.connect("/actuators/command", COMMAND, [offered], rihs01="not a hash")
    bag.write("/actuators/command", 1, _command(0))
    bag.finalise()
    topics = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["topics_with_message_count"]
    meta = topics[0]["topic_metadata"]
    assert meta["type"] == COMMAND
    assert meta["type_description_hash"] == type_description_hash(COMMAND)  # not the bad one
    assert meta["offered_qos_profiles"][0]["depth"] == 10
    with pytest.raises(BagWriteError, match="cannot add /x to the bag"):
        BagRecording(tmp_path / "bag2").connect("/x", "no_pkg/msg/Nothing")


def test_data_reach_the_disk_once_the_flush_period_passed(tmp_path):
    from rrr3_recording.reindex import recover_mcap

    clock = _Clock()
    bag = BagRecording(tmp_path / "bag", flush_period=0.25, clock=clock)
    bag.connect("/clock", CLOCK)
    bag.write("/clock", 1, _clock(0))
    assert not bag.flush_due()
    clock.now += 0.25
    assert bag.flush_due()
    bag.flush()
    assert not bag.flush_due()
    _, messages, info = recover_mcap(next((tmp_path / "bag").glob("*.mcap")))
    assert info["truncated"] and len(messages) == 1       # on disk before finalise
    assert not BagRecording(tmp_path / "other", flush_period=0.0, clock=clock).flush_due()
    bag.finalise()


def test_a_write_error_is_a_bag_write_error_and_what_was_written_is_kept(tmp_path):
    bag = BagRecording(tmp_path / "bag")
    bag.connect("/clock", CLOCK)
    real, calls = bag.writer.write, [0]

    def failing(conn, stamp, data):
        calls[0] += 1
        if calls[0] > 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(conn, stamp, data)

    bag.writer.write = failing  # type: ignore[method-assign]  # a disk that fills up
    for k in range(3):
        bag.write("/clock", k, _clock(k))
    with pytest.raises(BagWriteError, match="cannot write to .*No space left on device"):
        bag.write("/clock", 3, _clock(3))
    assert bag.counts == {"/clock": 3}
    assert bag.finalise() is None
    assert len(read_messages(tmp_path / "bag")["/clock"]) == 3


def test_an_existing_output_or_a_bad_storage_is_refused(tmp_path):
    with pytest.raises(RecorderError, match="storage 'zip' is not one of"):
        BagRecording(tmp_path / "bag", "zip")
    BagRecording(tmp_path / "bag").finalise()
    with pytest.raises(RecorderError, match="exists already; not overwriting"):
        BagRecording(tmp_path / "bag")
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("keep me")
    with pytest.raises(RecorderError, match="not a rosbag2 bag directory"):
        BagRecording(other, overwrite=True)
    assert (other / "keep.txt").read_text() == "keep me"
    BagRecording(tmp_path / "bag", overwrite=True).finalise()   # a bag: replaced
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(RecorderError, match="cannot create the bag at"):
        BagRecording(blocker / "bag")


def test_a_switch_writes_what_both_subscriptions_deliver_once():
    dedup = SwitchDedup(1, 2)
    assert dedup.first_delivery(1, b"a") and dedup.first_delivery(1, b"b")
    assert not dedup.first_delivery(2, b"a")          # the old one wrote it
    assert dedup.first_delivery(2, b"c")              # only the new one has it
    assert not dedup.first_delivery(1, b"c")
    assert dedup.first_delivery(1, b"a")              # a second, genuine copy of a
    assert not dedup.first_delivery(2, b"a")
    assert dedup.first_delivery(3, b"a")              # not part of the switch: always written


def test_the_topic_list_resolves_against_the_namespace_and_knows_the_cell_types():
    cell = {"/setpoint": "rrr3_msgs/msg/CartesianSetpoint", "/clock": CLOCK}

    def resolve(name: str) -> str:
        return name if name.startswith("/") else f"/cell2/{name}"

    assert wanted_topics(None, resolve, cell) == {"/cell2/setpoint": cell["/setpoint"],
                                                  "/cell2/clock": CLOCK}
    assert wanted_topics(["setpoint", "/clock", "/rosout"], resolve, cell) == {
        "/cell2/setpoint": cell["/setpoint"], "/clock": CLOCK, "/rosout": None}
    assert wanted_topics({"x": "std_msgs/msg/String"}, resolve, cell) == {
        "/cell2/x": "std_msgs/msg/String"}


def test_ready_problems_name_each_missing_match_and_message():
    pub = SimpleNamespace(topic_name="/a", get_subscription_count=lambda: 1)
    other_sub = SimpleNamespace(topic_name="/a")
    matched = {"/a": 1}
    assert ready_problems(["/a"], {"/a": 3}, matched.__getitem__, [pub],
                          published={"/a": 3}) == []
    assert ready_problems(["/a"], {"/a": 3}, matched.__getitem__, [pub], [other_sub]) == [
        "/a: a publisher matched 1 of 2 subscriptions"]
    assert ready_problems(["/a"], {}, lambda _t: 0, [pub], published={"/a": 2}) == [
        "/a: the recorder matched 0 of 1 publishers",
        "/a: 0 of the 2 messages published so far recorded"]
    assert ready_problems([], {}, lambda _t: 0, [pub]) == []   # only recorded topics count


def test_the_qos_follows_the_publishers_as_rosbag2_adapts_it():
    assert adapted_qos([], False, 100) == (False, False, 100)
    assert adapted_qos([], True, 100) == (False, True, 100)        # transient local by design
    assert adapted_qos([(False, True, 60), (False, True, 1000)], True, 100) == (False, True, 2120)
    assert adapted_qos([(False, True, 10)], False, 100) == (False, True, 100)
    assert adapted_qos([(True, True, 10), (False, False, 10)], False, 100) == (True, False, 100)


def test_the_status_warns_once_a_step_is_missing():
    cov = {"gaps": 1, "missing": 2, "topics": {
        "/a": {"count": 5, "missing": 2, "gap_count": 1}}}
    assert status_summary(cov, {"/a": 5, "/b": 1}) == (
        True, "6 messages, 2 topics, 1 gaps, 2 steps missing",
        [("/a", "count=5 missing=2 gaps=1")])
    assert status_summary({"gaps": 0, "missing": 0, "topics": {}}, {})[0] is False


def test_the_core_imports_without_rclpy(tmp_path):
    probe = tmp_path / "no_rclpy"
    probe.mkdir()
    (probe / "rclpy.py").write_text("raise ImportError('rclpy is not importable here')\n")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import rrr3_recording.recording, "
            "rrr3_recording.coverage; print(sorted(m for m in sys.modules if m == 'rclpy'))")
    out = subprocess.run([sys.executable, "-c", code, str(probe)], capture_output=True,
                         text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stderr
