"""The simulator driven through the standard command interfaces, one process, a private
rclpy.Context, every wait bounded: stand-in nodes publish exactly as a forward_command_controller
(std_msgs/Float64MultiArray on ``/<name>/commands``, layout empty, data = the efforts) and
topic_based_ros2_control (sensor_msgs/JointState on its command topic: name and effort, position
and velocity empty, header.stamp = the time of the state it answers) do. A lockstep run answered
through either (and a realtime one) completes every step with the efforts applied and nothing
refused; a bad JointState is rejected (counted, logged, zero torque for its step); a second
writer on the command topic in use is named as an intruder."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from graph_support import spin_until
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rrr3_msgs.msg import ActuatorState
from rrr3_sim.simulator_node import JOINT_NAMES, SimulatorNode

GOOD = [1.0, 0.5, -0.5]
ACTUATED = list(JOINT_NAMES[:3])


class StandardEcho(Node):
    """Answers each ActuatorState with GOOD efforts through ``interface``: as the
    forward_command_controller ``effort_controller`` (Float64MultiArray on ~/commands) or as
    topic_based_ros2_control (JointState on joint_commands, the actuated joints named in reverse
    order, stamped with the answered sample's stamp). ``bad_at``: the step answered with a
    JointState that lacks a joint. Collects /rosout."""

    def __init__(self, ctx, interface: str, bad_at: int = -1):
        super().__init__("effort_controller" if interface == "float64_multi_array"
                         else "controller_manager", context=ctx)
        self.interface, self.bad_at = interface, bad_at
        if interface == "float64_multi_array":
            self.pub = self.create_publisher(Float64MultiArray, "~/commands", 10)
        else:
            self.pub = self.create_publisher(JointState, "joint_commands", 10)
        self.create_subscription(ActuatorState, "actuators/state", self._on_state, 10)
        self.logs: list[Any] = []
        self.create_subscription(Log, "/rosout", self.logs.append, 100)
        self.answered = 0

    def _on_state(self, msg):
        if self.interface == "float64_multi_array":
            out: Any = Float64MultiArray()
            out.data = list(GOOD)
        else:
            out = JointState()
            out.header.stamp = msg.header.stamp
            names, effort = ACTUATED[::-1], GOOD[::-1]
            if msg.step == self.bad_at:
                names, effort = names[:2], effort[:2]
            out.name, out.effort = names, effort
        self.pub.publish(out)
        self.answered += 1

    def lines(self, text):
        return [m.msg for m in self.logs if m.name == "simulator" and text in m.msg]


def _sim(ctx, **params) -> SimulatorNode:
    return SimulatorNode(context=ctx, keep_history=True,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


@pytest.mark.parametrize("interface", ["float64_multi_array", "joint_state"])
def test_a_lockstep_run_through_a_standard_interface_completes_with_nothing_refused(graph,
                                                                                   interface):
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.05, status_decimation=1000, command_interface=interface))
    ctl = add(StandardEcho(ctx, interface))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.error is None
    h = sim.history()
    assert len(h["t"]) == 50 and np.all(h["applied_torque"] == GOOD)
    assert (sim.refused_commands, sim.rejected_commands, sim.stale_commands) == (0, 0, 0)
    assert sim.command_publishers == ["/" + ctl.get_name()] and sim.intruders == []


@pytest.mark.parametrize("interface", ["float64_multi_array", "joint_state"])
def test_a_realtime_run_through_a_standard_interface_applies_the_efforts(graph, interface):
    """Realtime: the answer to sample 0 starts the clock, the latest command is held (a
    watchdog_timeout far above any scheduling pause here: only the interface is under test)."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, timing="realtime", duration=0.05, status_decimation=1000,
                   command_interface=interface, watchdog_timeout=2.0))
    add(StandardEcho(ctx, interface))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.watchdog_trips == 0
    assert (sim.refused_commands, sim.rejected_commands) == (0, 0)
    assert len(sim.history()["t"]) == 50 and np.all(sim.history()["applied_torque"] == GOOD)


def test_a_bad_joint_state_is_rejected_counted_logged_and_its_step_gets_zero_torque(graph):
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.02, status_decimation=1000, command_interface="joint_state"))
    ctl = add(StandardEcho(ctx, "joint_state", bad_at=5))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.rejected_commands == 1 and sim.refused_commands == 0
    tau = sim.history()["applied_torque"]
    assert np.all(tau[5] == 0.0) and np.all(np.delete(tau, 5, axis=0) == GOOD)
    spin_until(exe, lambda: ctl.lines("no effort for active_joint_1"), 5.0, "the log line")


class Stray(Node):
    """A second writer on the command topic; as JointState it sends efforts stamped 0 (a step
    long passed) on every sample."""

    def __init__(self, ctx, interface: str):
        super().__init__("stray", context=ctx)
        self.interface = interface
        if interface == "float64_multi_array":
            self.pub = self.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
        else:
            self.pub = self.create_publisher(JointState, "/joint_commands", 10)
            self.create_subscription(ActuatorState, "/actuators/state", self._on_state, 10)
        self.sent = 0

    def _on_state(self, msg):
        if msg.step > 0:
            out = JointState(name=ACTUATED, effort=[150.0, -150.0, 150.0])
            self.pub.publish(out)
            self.sent += 1


@pytest.mark.parametrize("interface", ["float64_multi_array", "joint_state"])
def test_a_second_writer_on_the_standard_command_topic_is_named_as_intruder(graph, interface):
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.3, status_decimation=1000, command_interface=interface,
                   intruder_check_period=0.02))
    ctl = add(StandardEcho(ctx, interface))
    spin_until(exe, lambda: sim._paired, 20.0, "the pairing")
    stray = add(Stray(ctx, interface))
    spin_until(exe, lambda: sim.intruders or sim.stopped, 20.0, "the intruder verdict")
    assert sim.intruders == ["/stray"], (sim.intruders, sim.command_publishers)
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.command_publishers == sorted(["/stray", "/" + ctl.get_name()])
    assert np.all(sim.history()["applied_torque"] == GOOD)  # the stray's stale efforts never act
    # every stray command the running simulator took is stale (the answer to the last sample
    # may come after the run ended: not judged)
    assert sim.refused_commands == 0 and sim.rejected_commands == 0
    if interface == "joint_state":
        assert stray.sent >= 100 and stray.sent - 1 <= sim.stale_commands <= stray.sent
