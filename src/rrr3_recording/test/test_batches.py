"""rrr3_recording.batches without ROS: batches (serialized with rosbags' typestore, as a
simulator's SimulatorBatch and a controller's ControllerStatusBatch) expanded into the per-step
messages, their order, contents and log times; a lost batch counted by its sequence number; a
garbled batch refused with BatchError and counted; the expansion written by BagRecording gives
the same bag (payloads, coverage) as the per-step messages written one by one. One test shows
the module imports in an interpreter that refuses rclpy.
"""
from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from rrr3_recording.bag_io import fallback_typestore, read_messages
from rrr3_recording.batches import (
    BATCH_FIELDS,
    BATCHED_TOPICS,
    BatchError,
    BatchExpander,
)
from rrr3_recording.recording import BagRecording

STORE = fallback_typestore()
T = STORE.types
DT_NS = 1_000_000
SIM_BATCH = "rrr3_msgs/msg/SimulatorBatch"
CTL_BATCH = "rrr3_msgs/msg/ControllerStatusBatch"


def _time(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(step: int):
    return T["std_msgs/msg/Header"](stamp=_time(step * DT_NS), frame_id="")


def _v3(*xs: float) -> np.ndarray:
    return np.array(xs, dtype=float)


def _step_messages(k: int) -> dict[str, object]:
    """One step's messages of every SimulatorBatch field (joint states and status every 2)."""
    out = {
        "clock": T["rosgraph_msgs/msg/Clock"](clock=_time(k * DT_NS)),
        "state": T["rrr3_msgs/msg/ActuatorState"](
            header=_header(k), step=k, session=7, position=_v3(k, 0.5, -1.0 / 3.0),
            velocity=_v3(1, 2, 3), acceleration=_v3(0, 0, k), effort=_v3(0.1, 0.2, 0.3)),
        "platform": T["rrr3_msgs/msg/PlatformState"](
            header=_header(k), pose=_v3(0.49, 0.29, k * 1e-3), velocity=_v3(0, 0, 0),
            acceleration=_v3(1e-300, -0.0, 5e-324)),
        "disturbance": T["rrr3_msgs/msg/Disturbance"](header=_header(k), effort=_v3(k, k, k),
                                                      model="harmonic"),
        "commands": T["rrr3_msgs/msg/TorqueCommand"](header=_header(k), step=k, session=7,
                                                     effort=_v3(1.5, -2.5, k)),
    }
    if k % 2 == 0:
        out["joint_states"] = T["sensor_msgs/msg/JointState"](
            header=_header(k), name=[f"j{i}" for i in range(9)], position=np.arange(9.0),
            velocity=np.ones(9), effort=np.zeros(9))
        out["status"] = T["rrr3_msgs/msg/SimulatorStatus"](
            header=_header(k), step=k, timing="lockstep", rejected_commands=0, saturated_steps=k,
            deadline_misses=0, missed_commands=0, refused_commands=0, stale_commands=1,
            watchdog_trips=0, session=7, clock_running=True, command_publishers=["/controller"],
            intruders=[], saturated=False, watchdog_tripped=False, singularity_margin=0.6,
            message="started" if k == 0 else "")
    return out


def _sim_batch(seq: int, steps: range, extra_command=None) -> tuple[bytes, dict[str, list]]:
    """(CDR of a SimulatorBatch of ``steps``, field -> its messages)."""
    fields: dict[str, list] = {f: [] for f, _t, _e in BATCH_FIELDS[SIM_BATCH]}
    for k in steps:
        for f, m in _step_messages(k).items():
            fields[f].append(m)
    if extra_command is not None:
        fields["commands"].append(extra_command)
    msg = T[SIM_BATCH](session=7, sequence=seq, first_step=steps[0], last_step=steps[-1],
                       commands=fields["commands"], joint_states=fields["joint_states"],
                       status=fields["status"], **_columns(fields))
    return bytes(STORE.serialize_cdr(msg, SIM_BATCH)), fields


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _columns(fields: dict[str, list]) -> dict[str, Any]:
    """The column groups of a SimulatorBatch holding ``fields``' clock, state, platform and
    disturbance messages (one row each, vectors flat), as a simulator fills them."""
    def col(msgs, get, dtype=float):
        return np.array([v for m in msgs for v in np.atleast_1d(get(m))], dtype=dtype)

    st, pl, di = fields["state"], fields["platform"], fields["disturbance"]
    return {"clock_ns": col(fields["clock"], lambda m: _ns(m.clock), np.int64),
            "state_ns": col(st, lambda m: _ns(m.header.stamp), np.int64),
            "state_step": col(st, lambda m: m.step, np.uint64),
            **{f"state_{f}": col(st, lambda m, f=f: getattr(m, f))
               for f in ("position", "velocity", "acceleration", "effort")},
            "platform_ns": col(pl, lambda m: _ns(m.header.stamp), np.int64),
            **{f"platform_{f}": col(pl, lambda m, f=f: getattr(m, f))
               for f in ("pose", "velocity", "acceleration")},
            "disturbance_ns": col(di, lambda m: _ns(m.header.stamp), np.int64),
            "disturbance_effort": col(di, lambda m: m.effort),
            "disturbance_model": di[0].model if di else ""}


def _status(k: int):
    return T["rrr3_msgs/msg/ControllerStatus"](
        header=_header(k), step=k, mode="flrac_afc", pose_error=_v3(1e-5, 0, 0),
        velocity_error=_v3(0, 0, 0), disturbance_estimate=_v3(0, 0, 0), effort=_v3(1, 2, 3),
        saturated=False, near_singularity=False, singularity_margin=0.6, setpoint_stale=False,
        rejected_inputs=0, message="", rejected_samples=0, rejected_setpoints=0,
        stale_setpoints=0, setpoint_held=False, inertia_estimate=_v3(0.1, 0.1, 0.1))


def _ctl_batch(seq: int, steps: range) -> bytes:
    msg = T[CTL_BATCH](sequence=seq, status=[_status(k) for k in steps])
    return bytes(STORE.serialize_cdr(msg, CTL_BATCH))


def _cdr(msg, typ: str) -> bytes:
    return bytes(STORE.serialize_cdr(msg, typ))


def test_expansion_gives_every_message_of_its_topic_in_order():
    ex = BatchExpander(STORE)
    data, fields = _sim_batch(0, range(0, 5))
    items = ex.expand("/simulator/batch", data, recv_ns=10_000_000_000)
    for field, topic, typ in BATCH_FIELDS[SIM_BATCH]:
        got = [i.data for i in items if i.topic == "/" + topic]
        assert got == [_cdr(m, typ) for m in fields[field]], topic
        assert {i.msgtype for i in items if i.topic == "/" + topic} <= {typ}
    assert len(items) == sum(len(v) for v in fields.values()) == 5 * 5 + 3 * 2
    assert ex.summary()["/simulator/batch"] == {"received": 1, "garbled": 0, "lost": 0,
                                                "messages": len(items)}
    # every batched per-step topic is known, with its batch
    assert set(ex.topics()) == {"/" + t for t in BATCHED_TOPICS}
    assert ex.batch_of("/actuators/command") == "/simulator/batch"
    assert ex.batch_of("/controller/status") == "/controller/batch"
    assert ex.batch_of("/setpoint") is None


def test_log_times_follow_the_stamps_and_increase_per_topic():
    ex = BatchExpander(STORE)
    recv = 10_000_000_000
    items = ex.expand("/simulator/batch", _sim_batch(0, range(0, 5))[0], recv)
    state = [i.log_ns for i in items if i.topic == "/actuators/state"]
    # the last step's message at the receive time, the earlier ones a dt apart before it
    assert state == [recv - (4 - k) * DT_NS for k in range(5)]
    # a batch received soon after (less than its span later): still increasing per topic
    items = ex.expand("/simulator/batch", _sim_batch(1, range(5, 10))[0], recv + 1000)
    later = [i.log_ns for i in items if i.topic == "/actuators/state"]
    assert later[0] > state[-1] and later == sorted(later) and len(set(later)) == 5


def test_namespace_and_controller_batches():
    ex = BatchExpander(STORE, resolve=lambda t: "/cell2/" + t)
    items = ex.expand("/cell2/controller/batch", _ctl_batch(0, range(3)), 5)
    assert [i.topic for i in items] == ["/cell2/controller/status"] * 3
    assert [i.data for i in items] == [_cdr(_status(k), "rrr3_msgs/msg/ControllerStatus")
                                       for k in range(3)]
    with pytest.raises(BatchError, match="not a batch topic"):
        ex.expand("/controller/batch", _ctl_batch(1, range(3)), 5)


def test_a_sequence_gap_counts_lost_batches():
    ex = BatchExpander(STORE)
    ex.expand("/controller/batch", _ctl_batch(0, range(0, 2)), 1)
    ex.expand("/controller/batch", _ctl_batch(3, range(6, 8)), 2)   # 1 and 2 lost
    ex.expand("/controller/batch", _ctl_batch(4, range(8, 10)), 3)
    s = ex.summary()["/controller/batch"]
    assert (s["received"], s["lost"], s["garbled"], s["messages"]) == (3, 2, 0, 6)
    # a batch of step 0 again (a new run of the simulator): numbered afresh, nothing lost
    ex.expand("/controller/batch", _ctl_batch(0, range(0, 2)), 4)
    assert ex.summary()["/controller/batch"]["lost"] == 2


@pytest.mark.parametrize("garble", ["truncated", "empty", "noise", "wrong_type"])
def test_a_garbled_batch_is_refused_and_counted(garble):
    ex = BatchExpander(STORE)
    data, _ = _sim_batch(0, range(0, 3))
    bad = {"truncated": data[: len(data) // 2], "empty": b"",
           "noise": bytes(range(256)) * 3,
           "wrong_type": _ctl_batch(0, range(3))}[garble]
    with pytest.raises(BatchError, match="garbled"):
        ex.expand("/simulator/batch", bad, 1)
    assert ex.summary()["/simulator/batch"]["garbled"] == 1
    # the next good batch is expanded as ever
    assert len(ex.expand("/simulator/batch", _sim_batch(1, range(3, 6))[0], 2)) == 3 * 5 + 2 * 1


def test_an_empty_effort_command_survives_the_expansion():
    """A wrong-length (here empty) command is recorded as it came: the simulator rejects it."""
    bad = T["rrr3_msgs/msg/TorqueCommand"](header=_header(2), step=2, session=7,
                                           effort=np.zeros(0))
    ex = BatchExpander(STORE)
    items = ex.expand("/simulator/batch", _sim_batch(0, range(0, 3), extra_command=bad)[0], 1)
    cmds = [i.data for i in items if i.topic == "/actuators/command"]
    assert cmds[-1] == _cdr(bad, "rrr3_msgs/msg/TorqueCommand") and len(cmds) == 4


def test_a_batched_bag_equals_the_per_step_bag(tmp_path):
    """The same messages written one by one and from batches (the last one partial): equal
    payloads per topic in the same order, the same coverage; a lost batch shows as a gap."""
    steps, size = 23, 5
    plain = BagRecording(tmp_path / "plain", flush_period=0.0)
    batched = BagRecording(tmp_path / "batched", flush_period=0.0)
    ex = BatchExpander(STORE)
    for rec in (plain, batched):
        for topic, (_bt, typ) in BATCHED_TOPICS.items():
            rec.add_topic("/" + topic, typ)
    for k in range(steps):
        for field, topic, typ in BATCH_FIELDS[SIM_BATCH]:
            m = _step_messages(k).get(field)
            if m is not None:
                if not plain.connected("/" + topic):
                    plain.connect("/" + topic, typ)
                plain.write("/" + topic, k * DT_NS, _cdr(m, typ))
    for seq, first in enumerate(range(0, steps, size)):
        data, _ = _sim_batch(seq, range(first, min(first + size, steps)))
        for item in ex.expand("/simulator/batch", data, (first + size) * DT_NS):
            if not batched.connected(item.topic):
                batched.connect(item.topic, item.msgtype)
            batched.write(item.topic, item.log_ns, item.data)
    assert plain.counts == batched.counts
    assert plain.coverage.summary() == batched.coverage.summary()
    plain.finalise()
    batched.finalise()
    a, b = read_messages(tmp_path / "plain"), read_messages(tmp_path / "batched")
    assert set(a) == set(b) and len(a) == 7
    for topic in a:
        ta = [_cdr(m, m.__msgtype__) for _t, m in a[topic]]
        tb = [_cdr(m, m.__msgtype__) for _t, m in b[topic]]
        assert ta == tb, topic

    # a lost batch: its steps are the coverage's gaps
    gappy = BagRecording(tmp_path / "gappy", flush_period=0.0)
    gappy.add_topic("/actuators/state", "rrr3_msgs/msg/ActuatorState")
    ex = BatchExpander(STORE)
    for seq in (0, 2):
        for item in ex.expand("/simulator/batch", _sim_batch(seq, range(5 * seq, 5 * seq + 5))[0],
                              1):
            if item.topic == "/actuators/state":
                if not gappy.connected(item.topic):
                    gappy.connect(item.topic, item.msgtype)
                gappy.write(item.topic, item.log_ns, item.data)
    state = gappy.coverage.summary()["topics"]["/actuators/state"]
    assert state["missing"] == 5 and ex.lost["/simulator/batch"] == 1
    gappy.finalise()


def test_batches_module_imports_without_rclpy():
    probe = ("import importlib.abc, sys\n"
             "class R(importlib.abc.MetaPathFinder):\n"
             "    def find_spec(self, name, path=None, target=None):\n"
             "        if name.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rpyutils'):\n"
             "            raise ModuleNotFoundError(name)\n"
             "sys.meta_path.insert(0, R())\n"
             "import rrr3_recording.batches, rrr3_recording.bag_io\n"
             "assert 'rclpy' not in sys.modules\n"
             "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_columns_whose_lengths_disagree_are_a_garbled_batch():
    """A row count that the vectors do not match (two values for one state row) is refused."""
    fields: dict[str, list] = {f: [] for f, _t, _e in BATCH_FIELDS[SIM_BATCH]}
    for f, m in _step_messages(0).items():
        fields[f].append(m)
    cols = _columns(fields)
    cols["state_position"] = cols["state_position"][:2]
    msg = T[SIM_BATCH](session=7, sequence=0, first_step=0, last_step=0, commands=[],
                       joint_states=[], status=[], **cols)
    ex = BatchExpander(STORE)
    with pytest.raises(BatchError, match="garbled.*state_position holds 2 values for 1 rows"):
        ex.expand("/simulator/batch", bytes(STORE.serialize_cdr(msg, SIM_BATCH)), 1)
    assert ex.summary()["/simulator/batch"]["garbled"] == 1
