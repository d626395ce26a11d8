"""The ``play`` executable (rrr3_bringup.play): a recorded lockstep run replayed while the
project's recorder records the replay; the two bags agree message by message per topic (count,
order, payload bytes, header stamps) and the report's metrics of the replayed bag equal the
original's. With clock the player's /clock carries the bag time. A bag that cannot be played is
refused before any publisher exists (in process, and as the executable: exit 2); SIGINT in the
middle of a replay exits 0 without a traceback.

One short recorded cell run (module fixture, in process); the replays run in process (player and
recorder on one executor, the recorder ready before the first message); two process starts.
"""

from __future__ import annotations

import io
import json
import signal
import time
from pathlib import Path

import pytest
import rclpy
from process_support import Processes
from rclpy.executors import SingleThreadedExecutor
from ros2run import find_executable
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rrr3_bringup.cell import run_cell
from rrr3_bringup.play import CLOCK_TOPIC, PlayerNode, _argument
from rrr3_bringup.report import open_run, run_report_metrics
from rrr3_recording.bag_io import ROSBAG2_VERSION, fallback_typestore, read_messages
from rrr3_recording.errors import BagReadError
from rrr3_recording.recorder import RecorderNode
from rrr3_study.scenario import resolve

DURATION = 0.1
REPLAY_BOUND_S = 60.0
COMPILE_BOUND_S = 300.0


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A recorded lockstep run of the demo scenario (every cell topic). The bound is generous:
    after a build the control laws' kernels compile first (numba, up to a minute on a loaded
    machine), inside the cell's wall-time bound."""
    scenario = resolve("demo", duration=DURATION, name="play_original")
    res = run_cell(scenario, output_dir=tmp_path_factory.mktemp("play_original"), record=True,
                   wall_timeout=COMPILE_BOUND_S)
    assert res.bag is not None and res.steps == round(DURATION / 1e-3)
    return Path(res.bag)


@pytest.fixture()
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _replay(bag: Path, out: Path, ctx, **settings) -> tuple[PlayerNode, int]:
    """Play ``bag`` in process while a RecorderNode (every cell topic) records into ``out``;
    returns the player (its counters) and the system time [ns] taken just before its first
    turn (no message can be received before that plus its due offset)."""
    ex = SingleThreadedExecutor(context=ctx)
    rec = RecorderNode(out, context=ctx, use_global_arguments=False)
    player = PlayerNode(bag, context=ctx, use_global_arguments=False, **settings)
    try:
        ex.add_node(rec)
        ex.add_node(player)
        rec.wait_until_ready(ex, player.play_publishers, timeout=20.0)
        t_sys0, t0 = time.time_ns(), time.monotonic()
        while not player.done:
            assert time.monotonic() - t0 < REPLAY_BOUND_S, "the replay did not end"
            player.turn(ex)
            # the recorder takes what the turn published (one callback per spin_once)
            while True:
                before = sum(rec.counts.values())
                ex.spin_once(timeout_sec=0.0)
                if sum(rec.counts.values()) == before:
                    break
        assert player.wait_for_acks(10.0) == []
        rec.drain(ex, timeout=10.0)
        rec.close()
        assert rec.error is None
        return player, t_sys0
    finally:
        ex.shutdown(timeout_sec=1.0)
        player.destroy_node()
        rec.destroy_node()


def _raw(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(receive time ns, serialized bytes)] in bag order."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([bag], default_typestore=fallback_typestore()) as reader:
        for conn, t, data in reader.messages():
            out.setdefault(conn.topic, []).append((int(t), bytes(data)))
    return out


def _stamps(bag: Path) -> dict[str, list[int]]:
    """topic -> header stamps [ns] (the clock's value for /clock) of the stamped topics."""
    out = {}
    for topic, msgs in read_messages(bag).items():
        if topic == CLOCK_TOPIC:
            out[topic] = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs]
        elif hasattr(msgs[0][1], "header"):
            out[topic] = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs]
    return out


def _rate(bag: Path, least: float, longest_s: float) -> float:
    """At least ``least``, and fast enough for the replay to last at most ``longest_s`` [s
    wall] (a recording made while the kernels compiled spans tens of seconds of waiting)."""
    with AnyReader([bag]) as reader:
        span = (reader.end_time - reader.start_time) / 1e9
    return max(least, span / longest_s)


def _payloads(raw: dict[str, list[tuple[int, bytes]]]) -> dict[str, list[bytes]]:
    return {t: [d for _, d in v] for t, v in raw.items()}


def test_a_replay_recorded_again_equals_the_original(recorded, tmp_path, ctx):
    """clock:=false: every topic (the recorded /clock too) republished byte for byte, in order;
    the report's metrics.json content of the replayed bag is the original's."""
    rate = _rate(recorded, 2.0, 1.0)
    player, t_sys0 = _replay(recorded, tmp_path / "replay", ctx, clock=False, rate=rate)
    original, replay = _raw(recorded), _raw(tmp_path / "replay")
    assert player.published == sum(len(v) for v in original.values())
    assert sorted(replay) == sorted(original)
    for topic in original:
        assert len(replay[topic]) == len(original[topic]), topic
        assert _payloads(replay)[topic] == _payloads(original)[topic], f"{topic}: payloads differ"
    stamps_a, stamps_b = _stamps(recorded), _stamps(tmp_path / "replay")
    assert stamps_a.keys() == stamps_b.keys() and "/platform/state" in stamps_a
    assert stamps_a == stamps_b
    # paced, never early: each message is received no sooner than its due offset, which is its
    # recorded offset over the rate (2 ms for the system clock against the monotonic one)
    start = min(t for v in original.values() for t, _ in v)
    late = []
    for topic, msgs in original.items():
        for (t_a, _), (t_b, _) in zip(msgs, replay[topic], strict=True):
            due = (t_a - start) / rate
            assert t_b - t_sys0 >= due - 2e6, (topic, t_a, t_b)
            late.append((t_b - t_sys0 - due) / 1e9)
    span = (max(t for v in original.values() for t, _ in v) - start) / 1e9
    m_a = run_report_metrics(open_run(recorded))
    m_b = run_report_metrics(open_run(tmp_path / "replay"))
    assert m_a["rms_pos_err_m"] > 0 and m_a["coverage"]["topics"]
    assert json.dumps(m_b, sort_keys=True) == json.dumps(m_a, sort_keys=True)
    late.sort()
    print(f"replayed {player.published} messages on {len(original)} topics, a recorded span of "
          f"{span:.3f} s at rate {rate:.3g}; received after their due time by {late[0]:.4f} s "
          f"(least), {late[len(late) // 2]:.4f} s (median), {late[-1]:.4f} s (most)")


def test_with_clock_the_bag_time_is_published_and_the_rest_is_unchanged(recorded, tmp_path,
                                                                         ctx):
    rate = _rate(recorded, 4.0, 0.5)
    progress = io.StringIO()
    player, _ = _replay(recorded, tmp_path / "replay", ctx, clock=True, rate=rate,
                            clock_rate=200.0, progress=progress)
    original, replay = _raw(recorded), _raw(tmp_path / "replay")
    start = min(t for v in original.values() for t, _ in v)
    end = max(t for k, v in original.items() if k != CLOCK_TOPIC for t, _ in v)
    others = sorted(t for t in original if t != CLOCK_TOPIC)
    assert sorted(t for t in replay if t != CLOCK_TOPIC) == others
    for topic in others:
        assert _payloads(replay)[topic] == _payloads(original)[topic], topic
    clock = _stamps(tmp_path / "replay")[CLOCK_TOPIC]
    assert len(clock) == player.ticks >= 2
    # from the bag's start to the last message played (the recorded /clock is not played)
    assert clock[0] == start and clock[-1] == end
    assert all(b >= a for a, b in zip(clock, clock[1:], strict=False))
    # a tick every 1/clock_rate wall s: rate/clock_rate of bag time apart, the last one excepted
    steps = {b - a for a, b in zip(clock[:-1], clock[1:-1], strict=False)}
    period = round(1e9 / 200.0)
    assert steps and all(abs(d - period * rate) <= 1 for d in steps), steps
    text = progress.getvalue()
    assert "[play]" in text and text.endswith("\n")
    assert f"{player.published} messages" in text.rsplit("\r", 1)[-1]


def _foreign_bag(path: Path) -> Path:
    """A bag with a std_msgs/String topic and one of a type that is not installed."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("int32 x\n", "no_such_msgs/msg/Thing"))
    w = Writer(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
    w.open()
    string, thing = store.types["std_msgs/msg/String"], store.types["no_such_msgs/msg/Thing"]
    a = w.add_connection("/fine", string.__msgtype__, typestore=store)
    b = w.add_connection("/thing", thing.__msgtype__, typestore=store)
    w.write(a, 1, store.serialize_cdr(string(data="x"), string.__msgtype__))
    w.write(b, 2, store.serialize_cdr(thing(x=1), thing.__msgtype__))
    w.close()
    return path


def _other_definition_bag(path: Path) -> Path:
    """A std_msgs/String topic recorded from another definition of the type (one field more):
    its definition and type hash agree with each other, not with the installed type."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg("string data\nint32 extra\n", "std_msgs/msg/String"))
    string = store.types["std_msgs/msg/String"]
    w = Writer(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
    w.open()
    c = w.add_connection("/other", string.__msgtype__, typestore=store)
    w.write(c, 1, store.serialize_cdr(string(data="x", extra=1), string.__msgtype__))
    w.close()
    return path


def test_a_bag_that_cannot_be_played_is_refused_before_any_publisher(tmp_path, ctx, recorded):
    with pytest.raises(BagReadError, match="of another definition"):
        PlayerNode(_other_definition_bag(tmp_path / "other"), context=ctx,
                   use_global_arguments=False)
    bag = _foreign_bag(tmp_path / "foreign")
    probe = rclpy.create_node("play_probe", context=ctx)
    try:
        with pytest.raises(BagReadError, match="no_such_msgs/msg/Thing"):
            PlayerNode(bag, context=ctx, use_global_arguments=False)
        assert probe.count_publishers("/fine") == 0
        with pytest.raises(BagReadError, match=r"\['/nope'\] not in"):
            PlayerNode(recorded, topics=["/nope"], context=ctx, use_global_arguments=False)
        with pytest.raises(BagReadError, match="clock:=false plays the recorded /clock"):
            PlayerNode(recorded, topics=["clock"], context=ctx, use_global_arguments=False)
        with pytest.raises(BagReadError, match="not a rosbag2 bag"):
            PlayerNode(tmp_path / "missing", context=ctx, use_global_arguments=False)
        assert probe.count_publishers("/setpoint") == 0
        # the foreign bag plays once its unknown type is left out
        node = PlayerNode(bag, topics=["/fine"], context=ctx, use_global_arguments=False)
        assert list(node.publishers_by_topic) == ["/fine", CLOCK_TOPIC]
        node.destroy_node()
    finally:
        probe.destroy_node()


def test_the_bag_argument():
    assert _argument(["play", "some/bag", "--ros-args", "-p", "rate:=2.0"]) == "some/bag"
    assert _argument(["play", "--ros-args", "-p", "bag:=x"]) is None
    with pytest.raises(BagReadError, match="one bag expected"):
        _argument(["play", "a", "b"])


def test_the_executable_refuses_a_missing_bag_with_exit_2(tmp_path):
    with Processes() as procs:
        procs.start("play", [find_executable("rrr3_bringup", "play"), str(tmp_path / "none")])
        rc = procs.wait_exit("play", 60.0)
        procs.wait_output_end(10.0)
        log = list(procs.logs["play"])
    assert rc == 2, "\n".join(log)
    assert any("refused to start" in ln and "is not a rosbag2 bag" in ln for ln in log), log
    assert not any("Traceback" in ln for ln in log), log


def test_sigint_in_the_middle_of_a_replay_exits_0(recorded):
    with Processes() as procs:
        procs.start("play", [find_executable("rrr3_bringup", "play"), str(recorded),
                             "--ros-args", "-p", "loop:=true", "-p", "rate:=2.0"])
        procs.wait_line("play", lambda ln: ln.rstrip().endswith("ready"), 60.0)
        time.sleep(1.0)
        assert procs.running("play"), procs.report()
        procs.signal("play", signal.SIGINT)
        rc = procs.wait_exit("play", 15.0)
        procs.wait_output_end(10.0)
        log = list(procs.logs["play"])
    assert rc == 0, "\n".join(log)
    assert not any("Traceback" in ln for ln in log), "\n".join(log)
    done = [ln for ln in log if "signal:" in ln and "messages published" in ln]
    assert done and int(done[-1].split("signal: ")[1].split()[0]) > 0, log
