"""Batched recording (docs/recording.md, "Batches"), in one process.

* A lockstep run recorded from batches (the simulator's record_batch_steps, the controller's
  status_batch_samples, the recorder's batches; a span that does not divide the run, so the last
  batch is partial) gives the bag a recording of the per-step topics gives: per topic the same
  count, order, header stamps and payloads (the canonical CDR of each message, with the run's
  random session and the start-up race's stale count set aside), the same coverage, the same
  report metrics, and the cell's own result unchanged.
* A recorder with batches warns when the per-step topics have a writer and their batch none.
* A recorder with batches survives garbled batch input: logged, counted, the next good batch
  written.
* The simulator's partial batch goes out on SIGINT's way out (run_node's on_exit) and on a halt.
"""
from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rrr3_bringup.cell_run import run_cell
from rrr3_bringup.report import open_run, run_metrics
from rrr3_recording.bag_io import fallback_typestore
from rrr3_recording.batches import BATCH_KEY, BATCHED_TOPICS
from rrr3_recording.recording import COVERAGE_KEY
from rrr3_study.scenario import resolve

STORE = fallback_typestore()
#: Viewer topics made from the trajectory's /clock (its pose at the /clock time): with the live
#: /clock decimated their stamps differ by design; /diagnostics carries wall-time values.
NOT_COMPARED = {"/setpoint/pose", "/diagnostics"}
BATCHING = {"simulator": {"record_batch_steps": 7, "batch_live_decimation": 10},
            "controller": {"status_batch_samples": 7}}


def _canonical(msg, msgtype: str) -> bytes:
    if hasattr(msg, "session"):
        msg.session = 0  # drawn at random per run
    if hasattr(msg, "stale_commands"):
        # a lockstep start-up race (sample 0 re-sent before the controller's answer came, in
        # either run) counts the duplicate answer as stale
        msg.stale_commands = 0
        msg.message = re.sub(r"stale commands \d+", "stale commands N", msg.message)  # 'done: ...'
    return bytes(STORE.serialize_cdr(msg, msgtype))


def _bag(path) -> dict[str, list[bytes]]:
    """topic -> canonical payloads in bag order, lockstep re-sends (a payload equal to the
    previous one of its topic: a start-up race, in either run) left out."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[bytes]] = {}
    with AnyReader([Path(path)]) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic in NOT_COMPARED:
                continue
            data = _canonical(reader.deserialize(raw, conn.msgtype), conn.msgtype)
            seq = out.setdefault(conn.topic, [])
            if not seq or seq[-1] != data:
                seq.append(data)
    return out


def _custom(path) -> dict[str, str]:
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta.get("custom_data") or {}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    scenario = resolve("demo", duration=0.2)   # 200 steps: 28 batches of 7 and one of 4
    root = tmp_path_factory.mktemp("batches")
    plain = run_cell(scenario, output_dir=root / "plain", record=True, wall_timeout=300)
    batched = run_cell(scenario, output_dir=root / "batched", record=True, wall_timeout=300,
                       simulator_parameters=BATCHING["simulator"],
                       controller_parameters=BATCHING["controller"])
    return plain, batched


def test_a_batched_lockstep_bag_equals_the_per_step_one(runs):
    plain, batched = runs
    a, b = _bag(plain.bag), _bag(batched.bag)
    assert set(a) == set(b)
    for topic in sorted(set(BATCHED_TOPICS) | {"setpoint"}):
        name = "/" + topic
        assert len(a[name]) == len(b[name]) > 0, name
        assert a[name] == b[name], f"{name}: payloads differ"
    for topic in a:
        assert a[topic] == b[topic], topic
    # the last steps are there (the partial batch at the end): step 199's command and status
    assert len(a["/actuators/state"]) == 200 and len(a["/controller/status"]) == 200


def test_a_batched_bag_has_the_same_coverage_and_metrics(runs):
    plain, batched = runs
    pa, pb = open_run(plain.bag, warn=lambda _m: None), open_run(batched.bag,
                                                                 warn=lambda _m: None)
    assert run_metrics(pa) == run_metrics(pb)
    np.testing.assert_array_equal(pa.t, pb.t)
    np.testing.assert_array_equal(pa.torque, pb.torque)
    cov_a = json.loads(_custom(Path(plain.bag))[COVERAGE_KEY])
    cov_b = json.loads(_custom(Path(batched.bag))[COVERAGE_KEY])
    assert set(cov_a["topics"]) == set(cov_b["topics"]) and cov_b["topics"]
    assert cov_a["period_ns"] == cov_b["period_ns"] == 1_000_000
    for topic, s in cov_b["topics"].items():
        assert s["missing"] == 0 and s["gap_count"] == 0, topic
        # distinct steps (a start-up re-send, in either run, is a repeat)
        assert s["count"] - s["repeats"] == (cov_a["topics"][topic]["count"]
                                             - cov_a["topics"][topic]["repeats"]), topic
    counts = json.loads(_custom(Path(batched.bag))[BATCH_KEY])
    assert counts["/simulator/batch"]["received"] == 29          # ceil(200 / 7)
    assert all(c["garbled"] == 0 and c["lost"] == 0 for c in counts.values())
    assert BATCH_KEY not in _custom(Path(plain.bag))
    # the cell's own result (from the nodes' histories) is unchanged by batching
    assert plain.metrics == batched.metrics
    np.testing.assert_array_equal(plain.trace.actual_pose, batched.trace.actual_pose)


def test_the_recorder_survives_garbled_batches(graph, tmp_path):
    """Garbage, a truncated batch and a batch of the wrong type on simulator/batch: each
    logged and counted; the good batch after them is written."""
    from rrr3_msgs.msg import ControllerStatusBatch, SimulatorBatch
    from rrr3_recording.recorder import RecorderNode

    context, executor, add = graph
    rec = add(RecorderNode(tmp_path / "bag", topics=["actuators/state"], batches=True,
                           context=context))
    pub_node = add(rclpy.create_node("fake_simulator", context=context))
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = pub_node.create_publisher(SimulatorBatch, "simulator/batch", qos)
    assert rec.topics == {"/simulator/batch": "rrr3_msgs/msg/SimulatorBatch"}
    good = SimulatorBatch(session=3, sequence=1, first_step=0, last_step=1,
                          state_ns=[0, 1_000_000], state_step=[0, 1], state_position=[0.0] * 6,
                          state_velocity=[0.0] * 6, state_acceleration=[0.0] * 6,
                          state_effort=[0.0] * 6)
    from rclpy.serialization import serialize_message

    raw = serialize_message(good)
    wrong = serialize_message(ControllerStatusBatch(sequence=0))
    for data in (b"\x00\x01\x00\x00" + bytes(range(40)), raw[: len(raw) // 2], wrong, raw):
        pub.publish(data)
    deadline = 200
    while deadline and rec.counts.get("/actuators/state", 0) < 2:
        executor.spin_once(timeout_sec=0.05)
        deadline -= 1
    assert rec.counts.get("/actuators/state") == 2
    summary = rec.batch_summary()["/simulator/batch"]
    assert summary["garbled"] >= 2 and summary["received"] >= 1, summary
    assert summary["garbled"] + summary["received"] == 4
    assert not rec.closed and rec.error is None
    rec.close()
    assert json.loads(_custom(tmp_path / "bag")[BATCH_KEY])["/simulator/batch"] == summary


def _simulator_with_listener(graph, steps: int):
    from rclpy.parameter import Parameter

    from rrr3_common.qos import BATCH_QOS
    from rrr3_msgs.msg import ActuatorState, SimulatorBatch
    from rrr3_sim.simulator_node import SimulatorNode

    context, executor, add = graph
    sim = add(SimulatorNode(context=context, parameter_overrides=[
        Parameter("record_batch_steps", value=steps),
        Parameter("resend_period", value=0.01), Parameter("publish_robot_description",
                                                          value=False)]))
    got: list = []
    listener = add(rclpy.create_node("batch_listener", context=context))
    listener.create_subscription(SimulatorBatch, "simulator/batch", got.append, BATCH_QOS)
    # a controller that never answers: the lockstep simulator starts and re-sends sample 0
    listener.create_subscription(ActuatorState, "actuators/state", lambda _m: None, 10)
    return sim, executor, got


def _spin_until(executor, done, seconds: float = 20.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not done():
        executor.spin_once(timeout_sec=0.02)


def test_the_partial_batch_goes_out_on_sigint(graph):
    """The lockstep simulator started (a listener on its samples that never answers) and
    re-sending sample 0:
    nothing is due within 1000 steps, yet run_node's on_exit (SIGINT's way out) publishes what
    the batch holds; a second on_exit publishes nothing more."""
    from rrr3_sim import simulator_node

    sim, executor, got = _simulator_with_listener(graph, 1000)
    _spin_until(executor, lambda: sim.started and sim.resends >= 2)
    assert sim.started and not got
    simulator_node._on_exit(sim, "SIGINT")
    _spin_until(executor, lambda: bool(got))
    assert len(got) == 1
    batch = got[0]
    assert batch.sequence == 0 and batch.first_step == batch.last_step == 0
    # sample 0 and its re-sends, each with its /clock; the start's status
    assert len(batch.state_ns) == len(batch.state_step) == len(batch.clock_ns) >= 3
    assert len(batch.state_position) == 3 * len(batch.state_step)
    assert set(batch.state_step) == {0} and batch.session == sim.session
    assert [s.message for s in batch.status][:1] == ["started"]
    simulator_node._on_exit(sim, "SIGINT")
    _spin_until(executor, lambda: len(got) > 1, seconds=0.3)
    assert len(got) == 1


def test_the_partial_batch_goes_out_on_a_halt(graph):
    sim, executor, got = _simulator_with_listener(graph, 1000)
    _spin_until(executor, lambda: sim.started)
    sim.halt("enough")
    _spin_until(executor, lambda: bool(got))
    assert len(got) == 1 and got[0].status[-1].message == "halted: enough"


def test_a_recorder_with_batches_warns_when_nothing_batches(graph, tmp_path, monkeypatch):
    """A simulator without record_batch_steps beside a recorder with batches: the per-step
    topics have a publisher, their batch topic none; the recorder says so (once)."""
    from rrr3_msgs.msg import ActuatorState
    from rrr3_recording import recorder as recorder_module
    from rrr3_recording.recorder import RecorderNode

    monkeypatch.setattr(recorder_module, "UNBATCHED_GRACE_S", 0.2)
    context, executor, add = graph
    rec = add(RecorderNode(tmp_path / "bag", topics=["actuators/state"], batches=True,
                           context=context))
    warnings: list[str] = []
    real = rec.get_logger()

    class _Logger:
        def warning(self, msg, **kw):
            warnings.append(msg)
            return real.warning(msg, **kw)

        def __getattr__(self, name):
            return getattr(real, name)

    monkeypatch.setattr(rec, "get_logger", lambda: _Logger())
    node = add(rclpy.create_node("unbatched_simulator", context=context))
    node.create_publisher(ActuatorState, "actuators/state", 10)
    _spin_until(executor, lambda: any("has none" in w for w in warnings), seconds=10.0)
    assert [w for w in warnings if "has none" in w] and "/simulator/batch" in warnings[-1]
    _spin_until(executor, lambda: False, seconds=0.5)
    assert len([w for w in warnings if "has none" in w]) == 1
