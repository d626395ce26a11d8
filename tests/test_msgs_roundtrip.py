"""Every interface of rrr3_msgs, plus sensor_msgs/JointState and rosgraph_msgs/Clock, goes through a
real rclpy publisher and subscription (Fast DDS, serialised on the wire) and comes back equal.

The rrr3_msgs types are discovered from the ament index (``rosidl_interfaces`` resource, what
``ros2 interface list`` reads) and cross-checked against the package's share/rrr3_msgs/msg/*.msg;
the list of required types (REQUIRED_RRR3) is a floor, not the source. Each message gets
non-default values in every field, derived from its field types, and is compared field by field
exactly (arrays bit for bit). Each test owns a private ``rclpy.Context``; waiting is a bounded
``spin_once`` loop, never a sleep.
"""
from __future__ import annotations

import array
import glob
import importlib
import os
import time
from typing import Any

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_share_directory
from ament_index_python.resources import get_resource
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosidl_parser import definition as idl

#: The interfaces the graph needs at least; discovery may find more.
REQUIRED_RRR3 = {"CartesianSetpoint", "ActuatorState", "TorqueCommand", "ControllerStatus",
                 "Disturbance"}
DEADLINE_S = 10.0


def rrr3_message_names() -> list[str]:
    """Message names registered by rrr3_msgs in the ament index (e.g. 'ActuatorState')."""
    content, _prefix = get_resource("rosidl_interfaces", "rrr3_msgs")
    names = {os.path.splitext(os.path.basename(line))[0] for line in content.splitlines()
             if line.startswith("msg/") and line.endswith(".msg")}
    return sorted(names)


RRR3_TYPES = [f"rrr3_msgs/msg/{n}" for n in rrr3_message_names()]
STANDARD_TYPES = ["sensor_msgs/msg/JointState", "rosgraph_msgs/msg/Clock"]


def load_type(name: str) -> Any:
    pkg, kind, cls = name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), cls)


# ------------------------------------------------------------------ value generation from the IDL

class _Counter:
    def __init__(self) -> None:
        self.k = 0

    def next(self) -> int:
        self.k += 1
        return self.k


def _basic_value(typename: str, c: _Counter):
    k = c.next()
    if typename in ("double", "float"):
        return 0.5 + k * 0.25 if typename == "float" else float(np.pi * k + 1e-3 / k)
    if typename == "boolean":
        return True
    if typename in ("octet", "uint8", "char"):
        return (k % 200) + 1 if typename != "octet" else bytes([(k % 200) + 1])
    if typename.startswith("uint"):
        bits = int(typename[4:])
        return (1 << (bits - 1)) + k  # above the signed range: catches a narrowing on the wire
    if typename.startswith("int"):
        bits = int(typename[3:])
        return -(1 << (bits - 2)) - k
    raise NotImplementedError(f"no test value for IDL basic type {typename}")


def _value_for(slot, c: _Counter):
    if isinstance(slot, idl.BasicType):
        return _basic_value(slot.typename, c)
    if isinstance(slot, (idl.UnboundedString, idl.BoundedString)):
        return f"v{c.next()}-\u00e9"[: getattr(slot, "maximum_size", 64)]
    if isinstance(slot, (idl.UnboundedWString, idl.BoundedWString)):
        return f"w{c.next()}"
    if isinstance(slot, idl.NamespacedType):
        return make_message(load_type("/".join([*slot.namespaces, slot.name])), c)
    if isinstance(slot, idl.AbstractNestedType):
        n = slot.size if isinstance(slot, idl.Array) else (
            min(slot.maximum_size, 3) if isinstance(slot, idl.BoundedSequence) else 3)
        return [_value_for(slot.value_type, c) for _ in range(n)]
    raise NotImplementedError(f"no test value for IDL slot {slot!r}")


def make_message(cls: Any, c: _Counter | None = None):
    """An instance of ``cls`` with a non-default value in every field (recursively)."""
    c = c or _Counter()
    msg = cls()
    for field, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        setattr(msg, field, _value_for(slot, c))
    return msg


#: Python types of message arrays/sequences: fixed arrays are ndarrays, unbounded numeric sequences
#: (e.g. TorqueCommand.effort, float64[]) are array.array, others lists.
_SEQUENCES = (np.ndarray, list, tuple, array.array)


def assert_same(a, b, path: str = "msg") -> None:
    """Exact, field-by-field equality of two messages (nested, arrays compared bit for bit)."""
    if hasattr(a, "get_fields_and_field_types"):
        assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
        for field in a.get_fields_and_field_types():
            assert_same(getattr(a, field), getattr(b, field), f"{path}.{field}")
    elif isinstance(a, _SEQUENCES) or isinstance(b, _SEQUENCES):
        la, lb = list(a), list(b)
        assert len(la) == len(lb), f"{path}: length {len(la)} != {len(lb)}"
        for i, (x, y) in enumerate(zip(la, lb, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    else:
        if isinstance(a, float) or isinstance(b, float):
            assert np.float64(a).tobytes() == np.float64(b).tobytes(), f"{path}: {a!r} != {b!r}"
        else:
            assert a == b, f"{path}: {a!r} != {b!r}"


def differs(a, b) -> bool:
    try:
        assert_same(a, b)
    except AssertionError:
        return True
    return False


# ------------------------------------------------------------------ tests

def test_rrr3_types_discovered_match_the_msg_files():
    share = get_package_share_directory("rrr3_msgs")
    on_disk = sorted(os.path.splitext(os.path.basename(p))[0]
                     for p in glob.glob(os.path.join(share, "msg", "*.msg")))
    assert on_disk, f"no .msg files installed in {share}/msg"
    assert rrr3_message_names() == on_disk
    assert set(on_disk) >= REQUIRED_RRR3, f"missing interfaces: {REQUIRED_RRR3 - set(on_disk)}"


@pytest.mark.parametrize("type_name", RRR3_TYPES + STANDARD_TYPES)
def test_every_field_is_set_away_from_its_default(type_name):
    cls = load_type(type_name)
    msg = make_message(cls)
    blank = cls()
    for field in cls.get_fields_and_field_types():
        assert differs(getattr(msg, field),
                       getattr(blank, field)), f"{type_name}.{field} kept its default"


@pytest.mark.parametrize("type_name", RRR3_TYPES + STANDARD_TYPES)
def test_roundtrip_through_rclpy(type_name):
    cls = load_type(type_name)
    sent = make_message(cls)
    topic = "/rrr3_test/roundtrip/" + type_name.replace("/", "_")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received: list = []

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        pub_node = rclpy.create_node("roundtrip_pub", context=ctx)
        sub_node = rclpy.create_node("roundtrip_sub", context=ctx)
        pub = pub_node.create_publisher(cls, topic, qos)
        sub_node.create_subscription(cls, topic, received.append, qos)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(pub_node)
        executor.add_node(sub_node)
        deadline = time.monotonic() + DEADLINE_S
        while not received and time.monotonic() < deadline:
            pub.publish(sent)  # repeated until discovery has matched the pair
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)

    assert received, f"no {type_name} received within {DEADLINE_S} s"
    got = received[0]
    assert type(got) is cls
    assert got is not sent
    assert_same(sent, got)


@pytest.mark.parametrize("effort", [[], [1.5], [1.0, -2.0], [0.25, 0.5, 0.75], [1.0, 2.0, 3.0, 4.0],
                                    [float("nan"), 0.0, 0.0], [0.0, float("inf"), -float("inf")],
                                    list(np.linspace(-1.0, 1.0, 50))])
def test_torque_command_effort_keeps_any_length_and_any_float_over_dds(effort):
    """TorqueCommand.effort is an unbounded float64[]: a wrong-length or non-finite command arrives
    unchanged (length and bits), so the simulator, not the wire, rejects it (docs/nodes.md)."""
    from rrr3_msgs.msg import TorqueCommand

    sent = TorqueCommand()
    sent.step = 7
    sent.effort = effort
    received: list = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("effort_roundtrip", context=ctx)
        pub = node.create_publisher(TorqueCommand, "/rrr3_test/effort", qos)
        node.create_subscription(TorqueCommand, "/rrr3_test/effort", received.append, qos)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + DEADLINE_S
        while not received and time.monotonic() < deadline:
            pub.publish(sent)
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert received, "no TorqueCommand received"
    got = received[0]
    assert isinstance(got.effort, array.array) and len(got.effort) == len(effort)
    assert (np.asarray(got.effort, dtype=np.float64).tobytes()
            == np.asarray(effort, dtype=np.float64).tobytes())
    assert got.step == 7
