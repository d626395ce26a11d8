"""The simulator publishes its robot description: /robot_description (std_msgs/String, the URDF of
rrr3_model.urdf for the node's robot.* parameters) once at start, reliable and transient local with
depth 1, so that a subscriber that joins late (robot_state_publisher, RViz) still gets it; with
publish_robot_description false there is no such publisher. One process, a private context."""
from __future__ import annotations

import time

from graph_support import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from std_msgs.msg import String

from rrr3_common.qos import DESCRIPTION_QOS
from rrr3_model.urdf import robot_urdf
from rrr3_sim.simulator_node import SimulatorNode


def _sim(ctx, **params) -> SimulatorNode:
    return SimulatorNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                           for k, v in params.items()])


def test_a_late_subscriber_gets_the_description_once(graph):
    ctx, exe, add = graph
    sim = add(_sim(ctx, **{"robot.l1": 0.41}))
    offers = sim.get_publishers_info_by_topic("/robot_description")
    assert len(offers) == 1
    q = offers[0].qos_profile
    assert (q.durability, q.reliability) == (DurabilityPolicy.TRANSIENT_LOCAL,
                                             ReliabilityPolicy.RELIABLE)  # the graph has no depth
    end = time.monotonic() + 0.3  # published before anyone listens
    while time.monotonic() < end:
        exe.spin_once(timeout_sec=0.01)
    late = add(Node("late_viewer", context=ctx))
    got: list[String] = []
    late.create_subscription(String, "/robot_description", got.append, DESCRIPTION_QOS)
    spin_until(exe, lambda: got, 10.0, "the description")
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        exe.spin_once(timeout_sec=0.01)
    assert len(got) == 1
    assert got[0].data == robot_urdf(sim.robot)
    assert 'xyz="0.41 0.0 0.0"' in got[0].data  # the node's robot, not the packaged one


def test_publish_robot_description_false_publishes_none(graph):
    ctx, exe, add = graph
    sim = add(_sim(ctx, publish_robot_description=False))
    assert sim.get_publishers_info_by_topic("/robot_description") == []
