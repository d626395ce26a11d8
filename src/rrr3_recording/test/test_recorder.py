"""The recorder: round trip (rosbags and the independent mcap + mcap_ros2 reader), metadata as
Jazzy's ros2 bag record writes it, SIGINT/SIGTERM, overwrite refusal, unwritable path, write error.

Real rclpy (Fast DDS), no mocks of ROS; a write error (full disk) is injected into the writer.
"""

import errno
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml

os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
import rclpy.duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from rrr3_msgs.msg import CartesianSetpoint, ControllerStatus  # noqa: E402
from rrr3_recording.bag_io import (  # noqa: E402
    message_definition,
    read_messages,
    type_description_hash,
)
from rrr3_recording.errors import RecorderError  # noqa: E402
from rrr3_recording.recorder import QUEUE_DEPTH, RecorderNode  # noqa: E402

N_MSGS = 40
TOPICS = {"/setpoint": "rrr3_msgs/msg/CartesianSetpoint",
          "/controller/status": "rrr3_msgs/msg/ControllerStatus",
          "/joint_states": "sensor_msgs/msg/JointState", "/clock": "rosgraph_msgs/msg/Clock"}


@pytest.fixture()
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _messages(k: int):
    t_ns = 1_000_000 * k
    sp = CartesianSetpoint()
    sp.header.stamp.sec, sp.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    sp.pose = [0.5 + 1e-3 * k, 0.3 - 2e-3 * k, 1.3 + 1e-6 * k]
    sp.velocity = [0.1 * k, -0.2, 1e-9 * k]
    sp.acceleration = [np.pi, -np.e * k, 0.0]
    st = ControllerStatus()
    st.header.stamp = sp.header.stamp
    st.step = k
    st.mode = "flrac_afc"
    st.effort = [1.5 * k, -2.0, 3.25]
    st.disturbance_estimate = [20 * np.sin(0.05 * k), 0.0, -1e-3]
    st.saturated = bool(k % 3 == 0)
    st.message = f"sample {k}"
    js = JointState()
    js.header.stamp = sp.header.stamp
    js.name = [f"joint_{i}" for i in range(9)]
    js.position = [0.1 * i + k for i in range(9)]
    clk = Clock()
    clk.clock = sp.header.stamp
    return {"/setpoint": sp, "/controller/status": st, "/joint_states": js, "/clock": clk}


def _record(ctx, bag: Path, storage: str = "mcap", inject_error_after=None):
    """Publish N_MSGS on each topic through real DDS into a RecorderNode; return the recorder."""
    pub_node = rclpy.create_node("fake_cell", context=ctx)
    classes = {"/setpoint": CartesianSetpoint, "/controller/status": ControllerStatus,
               "/joint_states": JointState, "/clock": Clock}
    pubs = {t: pub_node.create_publisher(c, t, 10) for t, c in classes.items()}
    rec = RecorderNode(bag, topics=dict(TOPICS), storage=storage, context=ctx)
    if inject_error_after is not None:
        real_write, calls = rec._writer.write, [0]

        def failing_write(conn, ts, data):
            calls[0] += 1
            if calls[0] > inject_error_after:
                raise OSError(errno.ENOSPC, "No space left on device")
            real_write(conn, ts, data)

        rec._writer.write = failing_write  # type: ignore[method-assign]  # the fault injected
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        assert time.monotonic() < deadline, "the recorder's subscriptions were not discovered"
        ex.spin_once(timeout_sec=0.05)
    sent = []
    for k in range(N_MSGS):
        msgs = _messages(k)
        for t, m in msgs.items():
            pubs[t].publish(m)
        sent.append(msgs)
        ex.spin_once(timeout_sec=0.0)
    # with a fault injected, spin until the write after the last good one has been tried (the
    # recorder then stops): the fault must have happened before the recorder is closed
    target = min(N_MSGS * len(TOPICS),
                 10**9 if inject_error_after is None else inject_error_after + 1)
    deadline = time.monotonic() + 20.0
    while sum(rec.counts.values()) < target and not rec.closed:
        assert time.monotonic() < deadline, f"recorded only {rec.counts}"
        ex.spin_once(timeout_sec=0.05)
    rec.close()
    ex.shutdown()
    pub_node.destroy_node()
    return rec, sent


def _assert_same_setpoints(decoded, sent):
    assert len(decoded) == len(sent)
    for got, msgs in zip(decoded, sent, strict=True):
        exp = msgs["/setpoint"]
        assert (got["sec"], got["nanosec"]) == (exp.header.stamp.sec, exp.header.stamp.nanosec)
        assert list(got["pose"]) == list(exp.pose)          # bit-exact: CDR, not text
        assert list(got["velocity"]) == list(exp.velocity)
        assert list(got["acceleration"]) == list(exp.acceleration)


def test_mcap_round_trip_rosbags_and_independent_mcap_reader_agree(ctx, tmp_path):
    bag = tmp_path / "bag"
    rec, sent = _record(ctx, bag)
    assert rec.error is None and rec.counts == {t: N_MSGS for t in TOPICS}

    # reader 1: rosbags AnyReader with the bag's own message definitions
    msgs = read_messages(bag)
    via_rosbags = [{"sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec, "pose": m.pose,
                    "velocity": m.velocity, "acceleration": m.acceleration}
                        for _, m in msgs["/setpoint"]]
    _assert_same_setpoints(via_rosbags, sent)
    status = [m for _, m in msgs["/controller/status"]]
    assert [s.message for s in status] == [f"sample {k}" for k in range(N_MSGS)]
    assert [bool(s.saturated) for s in status] == [k % 3 == 0 for k in range(N_MSGS)]
    assert [list(m.name) for _, m in msgs["/joint_states"]][0] == [f"joint_{i}" for i in range(9)]

    # reader 2: the mcap library with its own ROS 2 decoder (schemas from the file)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcaps = list(bag.glob("*.mcap"))
    assert len(mcaps) == 1
    via_mcap, status_mcap = [], []
    with open(mcaps[0], "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == N_MSGS * len(TOPICS)
        for schema, channel, _message, dec in reader.iter_decoded_messages():
            if channel.topic == "/setpoint":
                via_mcap.append({"sec": dec.header.stamp.sec, "nanosec": dec.header.stamp.nanosec,
                                 "pose": dec.pose, "velocity": dec.velocity,
                                 "acceleration": dec.acceleration})
                assert schema is not None and schema.encoding == "ros2msg"
                assert schema.name == "rrr3_msgs/msg/CartesianSetpoint"
                assert channel.message_encoding == "cdr"
                assert "offered_qos_profiles" in channel.metadata
            elif channel.topic == "/controller/status":
                status_mcap.append(dec)
    _assert_same_setpoints(via_mcap, sent)
    for a, b in zip(status, status_mcap, strict=True):   # both readers decode identical values
        assert (a.step, a.mode, a.message, a.saturated) == (b.step, b.mode, b.message, b.saturated)
        assert (list(a.effort) == list(b.effort)
                and list(a.disturbance_estimate) == list(b.disturbance_estimate))


def test_metadata_is_what_jazzy_ros2_bag_record_writes(ctx, tmp_path):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    bag = tmp_path / "bag"
    _record(ctx, bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == N_MSGS * len(TOPICS)
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == set(TOPICS)
    for name, info in topics.items():
        tm = info["topic_metadata"]
        assert tm["type"] == TOPICS[name] and tm["serialization_format"] == "cdr"
        assert info["message_count"] == N_MSGS
        # the hash the publisher announced == the installed type description's == rosbags' own
        # computation from the stored message definition (three independent sources)
        assert tm["type_description_hash"] == type_description_hash(TOPICS[name])
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(message_definition(TOPICS[name]), TOPICS[name]))
        assert store.hash_rihs01(TOPICS[name]) == tm["type_description_hash"]
        qos = tm["offered_qos_profiles"]
        assert isinstance(qos, list) and len(qos) == 1      # one publisher
        assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
        assert qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


def test_message_definition_has_the_msg_text_and_its_dependencies():
    text = message_definition("rrr3_msgs/msg/ControllerStatus")
    assert text.startswith("# What the controller did")       # the installed .msg, comments kept
    sep = "\n" + "=" * 80 + "\n"
    assert text.count(sep) == 2
    assert sep + "MSG: std_msgs/Header\n" in text and sep + "MSG: builtin_interfaces/Time\n" in text
    assert text.index("MSG: std_msgs/Header") < text.index("MSG: builtin_interfaces/Time")


def test_sqlite3_round_trip(ctx, tmp_path):
    bag = tmp_path / "bag_sqlite"
    _record(ctx, bag, storage="sqlite3")
    assert list(bag.glob("*.db3"))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "sqlite3"
    msgs = read_messages(bag, topics=["/setpoint"])
    assert ([list(m.pose) for _, m in msgs["/setpoint"]]
            == [list(_messages(k)["/setpoint"].pose) for k in range(N_MSGS)])


def test_existing_output_is_not_overwritten_unless_asked(ctx, tmp_path):
    bag = tmp_path / "bag"
    _record(ctx, bag)
    before = (bag / "metadata.yaml").read_bytes()
    with pytest.raises(RecorderError, match="exists already; not overwriting"):
        RecorderNode(bag, topics=["/setpoint"], context=ctx)
    assert (bag / "metadata.yaml").read_bytes() == before
    other = tmp_path / "not_a_bag"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(RecorderError, match="not a rosbag2 bag directory"):
        RecorderNode(other, topics=["/setpoint"], overwrite=True, context=ctx)
    assert (other / "notes.txt").read_text() == "keep me"
    rec = RecorderNode(bag, topics=["/setpoint"], overwrite=True, context=ctx)   # a bag: replaced
    rec.close()
    rec.destroy_node()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 0


def test_unwritable_path_is_refused_with_a_clear_message(ctx, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(RecorderError, match=r"cannot create the bag at .*a_file/bag"):
        RecorderNode(blocker / "bag", topics=["/setpoint"], context=ctx)


def test_write_error_stops_the_recorder_and_keeps_what_was_written(ctx, tmp_path):
    bag = tmp_path / "bag"
    rec, _ = _record(ctx, bag, inject_error_after=25)
    assert rec.closed
    assert rec.error is not None and "No space left on device" in rec.error
    assert sum(rec.counts.values()) == 25
    msgs = read_messages(bag)
    assert sum(len(v) for v in msgs.values()) == 25      # finalised, readable, nothing half-written


def test_ready_wait_takes_a_history_sent_before_the_recorder_existed_and_drain_takes_the_rest(
        ctx, tmp_path):
    """The cell's start-up race: a transient-local window published before the recorder exists
    reaches it only asynchronously; wait_until_ready (bounded) returns once all of it is written,
    and names what is missing on timeout. drain() takes what is queued before close()."""
    pub_node = rclpy.create_node("early_pub", context=ctx)
    qos = QoSProfile(depth=N_MSGS, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    # exact match counts: no other test's endpoints
    topic = f"/ready_test_{uuid.uuid4().hex[:12]}/setpoint"
    pub = pub_node.create_publisher(CartesianSetpoint, topic, qos)
    for k in range(N_MSGS):
        pub.publish(_messages(k)["/setpoint"])
    rec = RecorderNode(tmp_path / "bag", topics={topic: TOPICS["/setpoint"]}, context=ctx)
    sub_qos = rec.subscription_qos[topic]
    assert sub_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and sub_qos.depth == QUEUE_DEPTH
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    try:
        rec.wait_until_ready(ex, [pub], published={topic: N_MSGS}, timeout=20.0)
        assert rec.counts == {topic: N_MSGS} and rec.matched_publishers(topic) == 1
        assert rec.ready_problems([pub]) == []
        other = SimpleNamespace(topic_name=topic)   # a subscriber the publisher has not matched
        assert (rec.ready_problems([pub], [other])
                == [f"{topic}: a publisher matched 1 of 2 subscriptions"])
        with pytest.raises(RecorderError,
                           match=rf"within 0.2 s .*{topic}: {N_MSGS} of the {N_MSGS + 1} messages"):
            rec.wait_until_ready(ex, [pub], published={topic: N_MSGS + 1}, timeout=0.2)
        for k in range(N_MSGS, 2 * N_MSGS):     # queued, not yet taken
            pub.publish(_messages(k)["/setpoint"])
        assert rec.drain(ex) == N_MSGS
        rec.close()
    finally:
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()
    poses = [list(m.pose) for _, m in read_messages(tmp_path / "bag")[topic]]
    assert poses == [list(_messages(k)["/setpoint"].pose) for k in range(2 * N_MSGS)]


def _reader_thread(stream, lines):
    for line in stream:
        lines.put(line.rstrip("\n"))
    lines.put(None)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_a_finalised_bag(ctx, tmp_path, sig):
    bag = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, "-m", "rrr3_recording.recorder", "--ros-args",
                             "-p", f"output_dir:={bag}", "-p", "topics:=['/setpoint']"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader_thread, args=(proc.stdout, lines), daemon=True).start()
    log: list[str] = []
    try:
        deadline = time.monotonic() + 30.0
        while not any(ln.rstrip().endswith("ready") for ln in log):
            line = lines.get(timeout=max(0.01, deadline - time.monotonic()))
            assert line is not None, "\n".join(log)
            log.append(line)
        node = rclpy.create_node("sig_pub", context=ctx)
        pub = node.create_publisher(CartesianSetpoint, "/setpoint", 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() < 1:   # discovery: bounded waits on the executor
            assert time.monotonic() < deadline, "recorder not discovered"
            ex.spin_once(timeout_sec=0.05)
        # DDS discovery is not symmetric: until the recorder has matched this writer, samples are
        # dropped. Warm up (bounded) until the recorder logs its first message, then send the run.
        warm = CartesianSetpoint()
        warm.pose = [-1.0, -1.0, -1.0]
        deadline = time.monotonic() + 20.0
        while not any("first message on /setpoint" in ln for ln in log):
            assert time.monotonic() < deadline, "\n".join(log)
            pub.publish(warm)
            ex.spin_once(timeout_sec=0.02)
            while not lines.empty():
                line = lines.get_nowait()
                assert line is not None, "\n".join(log)
                log.append(line)
        for k in range(N_MSGS):
            pub.publish(_messages(k)["/setpoint"])
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        proc.send_signal(sig)
        rc = proc.wait(timeout=20.0)
        ex.shutdown()
        node.destroy_node()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    while True:
        line = lines.get(timeout=10)
        if line is None:
            break
        log.append(line)
    text = "\n".join(log)
    assert rc == 0, text
    assert "Traceback" not in text, text
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    poses = [list(m.pose) for _, m in read_messages(bag)["/setpoint"]]
    assert meta["message_count"] == len(poses) > N_MSGS, text
    n_warm = len(poses) - N_MSGS
    assert poses[:n_warm] == [[-1.0, -1.0, -1.0]] * n_warm
    # none lost
    assert poses[n_warm:] == [list(_messages(k)["/setpoint"].pose) for k in range(N_MSGS)]


# ---------------------------------- the recorder in a graph: namespaces, QoS, discovery, gaps

def _spin_until(ex, cond, timeout=20.0, what=""):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, what
        ex.spin_once(timeout_sec=0.02)


def _ns() -> str:
    return f"/rec_{uuid.uuid4().hex[:10]}"   # a namespace of its own: no other test's endpoints


def test_topics_resolve_in_the_namespace_and_a_recorder_made_first_records_the_start_window(
        ctx, tmp_path):
    """The default topic list is relative; with the recorder made before the trajectory
    publisher exists, /<ns>/setpoint is subscribed transient local and gets the window."""
    ns = _ns()
    rec = RecorderNode(tmp_path / "bag", context=ctx, namespace=ns, status_period=0.0)
    assert set(rec.topics) == {ns + t for t in TOPICS} | {ns + t for t in (
        "/actuators/state", "/actuators/command", "/platform/state", "/disturbance",
        "/simulator/status",
        "/robot_markers", "/platform/pose", "/setpoint/pose", "/diagnostics",
        "/robot_description")}
    assert rec.subscription_qos[f"{ns}/setpoint"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert (rec.subscription_qos[f"{ns}/robot_description"].durability
            == DurabilityPolicy.TRANSIENT_LOCAL)
    assert rec.subscription_qos[f"{ns}/clock"].durability == DurabilityPolicy.VOLATILE
    pub_node = rclpy.create_node("late_trajectory", context=ctx, namespace=ns)
    qos = QoSProfile(depth=58, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = pub_node.create_publisher(CartesianSetpoint, "setpoint", qos)
    for k in range(51):                           # the start window, before anyone matched
        pub.publish(_messages(k)["/setpoint"])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    try:
        _spin_until(ex, lambda: rec.counts.get(f"{ns}/setpoint", 0) >= 51, what=str(rec.counts))
        rec.drain(ex)
        rec.close()
    finally:
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()
    msgs = read_messages(tmp_path / "bag")
    assert list(msgs) == [f"{ns}/setpoint"]
    assert [list(m.pose)
            for _, m in msgs[f"{ns}/setpoint"]] == [list(_messages(k)["/setpoint"].pose)
                                                                for k in range(51)]


def test_a_publisher_that_needs_other_qos_is_resubscribed_without_loss_or_duplicates(ctx, tmp_path):
    """A volatile publisher on a topic the recorder subscribed transient local (incompatible) is
    matched by a new subscription; messages published across the switch are written once."""
    ns = _ns()
    rec = RecorderNode(tmp_path / "bag", topics=["setpoint"], context=ctx, namespace=ns,
                       status_period=0.0)
    topic = f"{ns}/setpoint"
    assert rec.subscription_qos[topic].durability == DurabilityPolicy.TRANSIENT_LOCAL
    pub_node = rclpy.create_node("volatile_pub", context=ctx, namespace=ns)
    pub = pub_node.create_publisher(CartesianSetpoint, "setpoint", 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    try:
        _spin_until(ex, lambda: rec.subscription_qos[topic].durability == DurabilityPolicy.VOLATILE
                    and rec.matched_publishers(topic) == 1 and pub.get_subscription_count() >= 1,
                    what="not re-subscribed")
        for k in range(N_MSGS):
            pub.publish(_messages(k)["/setpoint"])
            ex.spin_once(timeout_sec=0.0)
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        _spin_until(ex, lambda: rec.counts.get(topic, 0) >= N_MSGS, what=str(rec.counts))
        rec.drain(ex)
        rec.close()
    finally:
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()
    poses = [list(m.pose) for _, m in read_messages(tmp_path / "bag")[topic]]
    assert poses == [list(_messages(k)["/setpoint"].pose) for k in range(N_MSGS)]


def test_named_topics_take_their_type_from_the_graph_and_all_records_topics_that_appear_later(
        ctx, tmp_path):
    from std_msgs.msg import String

    ns = _ns()
    pub_node = rclpy.create_node("graph_pub", context=ctx, namespace=ns)
    early = pub_node.create_publisher(String, "notes", 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    named = RecorderNode(tmp_path / "named", topics=[f"{ns}/notes", f"{ns}/later"], context=ctx,
                         discovery_timeout=10.0, status_period=0.0)
    assert named.topics == {f"{ns}/notes": "std_msgs/msg/String"}     # typed from the graph
    assert named.pending_topics == [f"{ns}/later"]                   # no publisher yet: waits
    every = RecorderNode(tmp_path / "all", record_all=True, context=ctx, namespace=ns,
                         status_period=0.0)
    ex.add_node(named)
    ex.add_node(every)
    try:
        later = pub_node.create_publisher(JointState, "later", 10)
        _spin_until(ex, lambda: f"{ns}/later" in named.topics and f"{ns}/later" in every.topics
                    and later.get_subscription_count() >= 2 and early.get_subscription_count() >= 2,
                    what=f"{named.topics} {every.topics}")
        time.sleep(0.5)                          # both sides of the match (asymmetric discovery)
        for k in range(5):
            early.publish(String(data=f"note {k}"))
            later.publish(_messages(k)["/joint_states"])
        for p in (early, later):
            assert p.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        _spin_until(ex, lambda: sum(named.counts.values()) >= 10 and
                    every.counts.get(f"{ns}/notes", 0) + every.counts.get(f"{ns}/later", 0) >= 10,
                    what=f"{named.counts} {every.counts}")
        named.close()
        every.close()
    finally:
        ex.shutdown()
        for n in (named, every, pub_node):
            n.destroy_node()
    for bag in ("named", "all"):
        msgs = read_messages(tmp_path / bag)
        assert [m.data for _, m in msgs[f"{ns}/notes"]] == [f"note {k}" for k in range(5)], bag
        assert len(msgs[f"{ns}/later"]) == 5, bag
    assert every.status_topic == f"{ns}/recorder/status"
    assert every.status_topic not in read_messages(tmp_path / "all")


def test_unknown_named_topic_type_not_installed_is_refused(ctx, tmp_path):
    with pytest.raises(RecorderError, match="cannot import the message class"):
        RecorderNode(tmp_path / "bag", topics={"/x": "no_such_pkg/msg/Nothing"}, context=ctx)


def test_live_gaps_go_to_the_log_the_status_topic_and_custom_data(ctx, tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    from rrr3_msgs.msg import ActuatorState

    ns = _ns()
    pub_node = rclpy.create_node("gappy_sim", context=ctx, namespace=ns)
    pub = pub_node.create_publisher(ActuatorState, "actuators/state", 100)
    sp = pub_node.create_publisher(CartesianSetpoint, "setpoint", 100)
    statuses: list[Any] = []
    pub_node.create_subscription(DiagnosticStatus, "recorder/status", statuses.append, 10)
    rec = RecorderNode(tmp_path / "bag", topics=["actuators/state", "setpoint"], context=ctx,
                       namespace=ns,
                       status_period=0.2)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    sent = [k for k in range(30) if not 10 <= k < 15]
    try:
        _spin_until(ex, lambda: rec.matched_publishers(f"{ns}/actuators/state") == 1 and
                    pub.get_subscription_count() >= 1 and sp.get_subscription_count() >= 1)
        time.sleep(0.5)
        for k in sent:
            m = ActuatorState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            m.step = k
            pub.publish(m)
            if k not in (20, 21):
                sp.publish(_messages(k)["/setpoint"])
        _spin_until(ex, lambda: sum(rec.counts.values()) >= 2 * len(sent) - 2, what=str(rec.counts))
        _spin_until(ex, lambda: any(s.level == DiagnosticStatus.WARN for s in statuses),
                    what="no status")
        cov = rec.coverage()
        rec.close()
    finally:
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()
    assert cov["period_ns"] == 1_000_000
    assert cov["topics"][f"{ns}/actuators/state"]["gaps"] == [[10, 14]]
    assert cov["topics"][f"{ns}/setpoint"]["gaps"] == [[10, 14], [20, 21]]
    assert cov["missing"] == 5 + 7 and cov["gaps"] == 3
    warn = [s for s in statuses if s.level == DiagnosticStatus.WARN][-1]
    assert "steps missing" in warn.message and {v.key for v in warn.values} == set(cov["topics"])
    meta = yaml.safe_load((tmp_path / "bag"
                           / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    import json

    assert json.loads(meta["custom_data"]["rrr3_recorder.coverage"]) == json.loads(json.dumps(cov))


def test_data_is_on_disk_within_the_flush_period_before_close(ctx, tmp_path):
    """What a SIGKILL would leave: the MCAP file holds the messages written more than
    flush_period ago (recovered by reindex's reader), without close()."""
    from rrr3_recording.reindex import recover_mcap

    pub_node = rclpy.create_node("flush_pub", context=ctx)
    topic = f"/flush_{uuid.uuid4().hex[:10]}/setpoint"
    pub = pub_node.create_publisher(CartesianSetpoint, topic, 10)
    rec = RecorderNode(tmp_path / "bag", topics={topic: TOPICS["/setpoint"]}, context=ctx,
                       flush_period=0.2,
                       status_period=0.0)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    ex.add_node(rec)
    try:
        _spin_until(ex, lambda: rec.matched_publishers(topic) == 1
                    and pub.get_subscription_count() >= 1)
        time.sleep(0.5)
        for k in range(N_MSGS):
            pub.publish(_messages(k)["/setpoint"])
        _spin_until(ex, lambda: rec.counts.get(topic, 0) >= N_MSGS, what=str(rec.counts))
        end = time.monotonic() + 0.5  # > flush_period: the timer flushes an idle recorder
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        channels, messages, info = recover_mcap(next((tmp_path / "bag").glob("*.mcap")))
        assert info["truncated"] and len(messages) == N_MSGS  # no footer yet, every message there
        assert [c[0] for c in channels.values()] == [topic]
    finally:
        rec.close()
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()


def test_cdr_stamp_step_reads_the_serialized_header_and_step():
    from rclpy.serialization import serialize_message

    from rrr3_msgs.msg import ActuatorState, TorqueCommand
    from rrr3_recording.bag_io import cdr_stamp_step

    for cls in (ActuatorState, TorqueCommand, ControllerStatus):
        for frame in ("", "a", "abc", "abcd", "abcdefgh", "base_link_x"):
            m = cls()
            m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 7, 123456789, frame
            m.step = 2**40 + 3
            assert cdr_stamp_step(serialize_message(m), True) == (7_123_456_789, 2**40 + 3), (cls,
                                                                                              frame)
    clk = Clock()
    clk.clock.sec, clk.clock.nanosec = 2, 5
    assert cdr_stamp_step(serialize_message(clk), False) == (2_000_000_005, None)
    with pytest.raises(ValueError):
        cdr_stamp_step(b"\x00\x01\x00\x00", True)
