"""The controller node's inputs: what it answers, what it refuses, how it reports it.

* Session echo: every TorqueCommand carries the ActuatorState.session of the sample
  it answers, also for a re-sent sample.
* Relative topic names: a namespaced controller lives on ``/<ns>/actuators/...``.
* Start: a sample is answered only once its own setpoint is there; no stale answer (zero
  torque) before the first pairing, however long the wait.
* Rejected inputs: non-finite sensor samples, non-finite / unreachable / singular setpoints and
  stale setpoints (stamped before the last answered sample) are each counted in ControllerStatus
  and logged with the running count; a rejected setpoint makes the controller hold the last good
  one (``setpoint_held``).

Private rclpy.Context per test, callbacks driven directly or over DDS with bounded waits.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from graph_support import open_loop_samples, spin_until
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter

from rrr3_common.qos import GRAPH_QOS, setpoint_qos
from rrr3_control.controller_node import ControllerNode
from rrr3_msgs.msg import ActuatorState, CartesianSetpoint, ControllerStatus, TorqueCommand

SESSION = 0x5EED_1234_ABCD


def _controller(ctx, namespace=None, **params) -> ControllerNode:
    kw = {} if namespace is None else {"namespace": namespace}
    return ControllerNode(context=ctx, keep_history=True, **kw,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


class Probe(Node):
    """Collects commands, statuses and /rosout lines; publishes samples and setpoints."""

    def __init__(self, ctx, prefix=""):
        super().__init__("inputs_probe", context=ctx)
        self.commands: list[Any] = []
        self.statuses: list[Any] = []
        self.logs: list[Any] = []
        self.create_subscription(TorqueCommand, prefix + "/actuators/command", self.commands.append,
                                 GRAPH_QOS)
        self.create_subscription(ControllerStatus, prefix + "/controller/status",
                                 self.statuses.append, 1000)
        self.create_subscription(Log, "/rosout", self.logs.append, 1000)
        self.pub_state = self.create_publisher(ActuatorState, prefix + "/actuators/state",
                                               GRAPH_QOS)
        self.pub_sp = self.create_publisher(CartesianSetpoint, prefix + "/setpoint",
                                            setpoint_qos(100))


def _connected(exe, probe, ctl):
    spin_until(exe, lambda: probe.pub_state.get_subscription_count() > 0
               and probe.pub_sp.get_subscription_count() > 0
               and ctl._pub_cmd.get_subscription_count() > 0
               and ctl._pub_status.get_subscription_count() > 0)


# ------------------------------------------------------------------------- session, names, start
@pytest.mark.parametrize("namespace", [None, "/cell2"])
def test_every_command_echoes_the_session_on_relative_topics(graph, namespace):
    ctx, exe, add = graph
    ctl = add(_controller(ctx, namespace))
    probe = add(Probe(ctx, namespace or ""))
    assert ctl._pub_cmd.topic_name == (namespace or "") + "/actuators/command"
    _connected(exe, probe, ctl)
    states, sps = open_loop_samples(4, SESSION)
    for st, sp in zip(states, sps, strict=True):
        probe.pub_sp.publish(sp)
        probe.pub_state.publish(st)
        n = len(probe.commands)
        spin_until(exe, lambda n=n: len(probe.commands) > n)
    probe.pub_state.publish(states[-1])  # a re-sent sample: the same answer, the same session
    spin_until(exe, lambda: len(probe.commands) > 4)
    assert [m.step for m in probe.commands] == [0, 1, 2, 3, 3]
    assert all(m.session == SESSION for m in probe.commands)
    assert list(probe.commands[-1].effort) == list(probe.commands[-2].effort)


def test_no_answer_before_the_sample_has_its_own_setpoint(graph):
    """Setpoints of other stamps are there, the sample's is not: the controller waits (no stale
    zero-torque answer after setpoint_timeout); once its setpoint comes, it answers with it."""
    ctx, exe, add = graph
    ctl = add(_controller(ctx, setpoint_timeout=0.05))
    states, sps = open_loop_samples(6, SESSION)
    for sp in sps[1:4]:
        ctl._on_setpoint(sp)
    ctl._on_state(states[0])
    end = time.monotonic() + 0.5  # ten setpoint_timeouts
    while time.monotonic() < end:
        exe.spin_once(timeout_sec=0.02)
    assert ctl.samples == 0 and ctl.stale_samples == 0
    ctl._on_setpoint(sps[0])
    assert ctl.samples == 1 and ctl.stale_samples == 0
    assert not ctl.history()["setpoint_stale"].any()


# ------------------------------------------------------------------------------ rejected inputs
def _publish_run(exe, probe, pairs):
    """Publish (setpoint or None, sample or None) pairs; after each sample wait for its answer."""
    for sp, st in pairs:
        if sp is not None:
            probe.pub_sp.publish(sp)
        if st is not None:
            n = len(probe.commands)
            probe.pub_state.publish(st)
            spin_until(exe, lambda n=n: len(probe.commands) > n)


def _logged(exe, probe, text, bound_s=5.0):
    spin_until(exe, lambda: any(text in m.msg for m in probe.logs), bound_s)
    return [m.msg for m in probe.logs if text in m.msg]


def test_rejected_inputs_are_counted_logged_and_a_refused_setpoint_holds_the_last_good(graph):
    ctx, exe, add = graph
    ctl = add(_controller(ctx))
    probe = add(Probe(ctx))
    _connected(exe, probe, ctl)
    states, sps = open_loop_samples(9, SESSION)
    sps[2].pose[0] = float("nan")                 # non-finite
    sps[3].pose[:] = [5.0, 5.0, 3.0]              # unreachable
    states[5].velocity[1] = float("inf")          # a bad sensor sample
    _publish_run(exe, probe, [(sps[k], states[k]) for k in range(7)])
    probe.pub_sp.publish(sps[1])                  # long after its sample was answered: stale
    _publish_run(exe, probe, [(sps[k], states[k]) for k in (7, 8)])

    assert [m.step for m in probe.commands] == list(range(9))
    assert all(np.all(np.isfinite(m.effort)) for m in probe.commands)
    assert (ctl.rejected_setpoints, ctl.rejected_samples, ctl.stale_setpoints) == (2, 1, 1)
    h = ctl.history()
    assert list(h["setpoint_held"]) == [k in (2, 3) for k in range(9)]
    good = np.array(sps[1].pose)
    assert np.array_equal(h["desired_pose"][2], good) and np.array_equal(h["desired_pose"][3], good)
    assert np.array_equal(h["desired_pose"][4], np.array(sps[4].pose))  # back on the stream
    assert not h["setpoint_stale"][[0, 1, 4, 6, 7, 8]].any()

    spin_until(exe, lambda: any(s.step == 8 for s in probe.statuses))
    by_step = {s.step: s for s in probe.statuses}
    assert by_step[2].setpoint_held and by_step[2].setpoint_stale and by_step[3].setpoint_held
    assert "setpoint refused" in by_step[3].message
    assert not by_step[4].setpoint_held
    assert (by_step[3].rejected_setpoints, by_step[3].rejected_inputs) == (2, 2)
    last = by_step[8]
    assert (last.rejected_setpoints, last.rejected_samples, last.stale_setpoints) == (2, 1, 1)
    assert last.rejected_inputs == 4 and not last.setpoint_held

    assert _logged(exe, probe, "rejected setpoint for t = 0.002000 s: non-finite pose")[0].endswith(
        "(1 rejected setpoints so far)")
    line = _logged(exe, probe, "rejected sensor sample for step 5")[0]
    assert "(1 rejected samples so far)" in line
    line = _logged(exe, probe, "setpoint for t = 0.001000 s came after")[0]
    assert "(1 stale setpoints so far)" in line


def test_an_unreachable_setpoint_is_named_as_such_and_a_low_margin_one_is_refused(graph):
    """Node callbacks driven directly: the reason of each refusal, as logged, and the threshold."""
    ctx, exe, add = graph
    probe = add(Probe(ctx))
    ctl = add(_controller(ctx))
    states, sps = open_loop_samples(3, SESSION)
    sps[1].pose[:] = [5.0, 5.0, 3.0]
    for k in range(3):
        ctl._on_setpoint(sps[k])
        ctl._on_state(states[k])
    assert ctl.rejected_setpoints == 1
    assert list(ctl.history()["setpoint_held"]) == [False, True, False]
    line = _logged(exe, probe, "rejected setpoint for t = 0.001")[0]
    assert "unreachable pose [5.0, 5.0, 3.0]" in line
    # the butterfly's margin is ~0.7 here: a threshold above it refuses every setpoint
    strict = add(ControllerNode("strict", context=ctx, keep_history=True, parameter_overrides=[
        Parameter("setpoint_min_margin", value=0.99)]))
    strict._on_setpoint(sps[0])
    strict._on_state(states[0])
    assert strict.rejected_setpoints == 1 and strict.samples == 1
    assert strict.history()["setpoint_held"][0]
    spin_until(exe, lambda: any(m.name == "strict" and "rejected setpoint" in m.msg
                                for m in probe.logs))
    line = [m.msg for m in probe.logs if m.name == "strict" and "rejected setpoint" in m.msg][0]
    assert "below setpoint_min_margin 0.99" in line, line


# ------------------------------------------------------------------- realtime: newest sample only
@pytest.mark.parametrize("newest, own_loop", [(True, False), (False, False), (True, True),
                                             (False, True)])
def test_a_burst_of_samples_is_answered_by_the_newest_only_and_the_rest_counted(graph, newest,
                                                                                 own_loop):
    """A late controller finds 8 samples queued at once (steps 0..7, their setpoints all there):
    with ``newest_sample_only`` it answers step 7 alone and counts 7 skipped samples (the
    simulator has stepped past them); without it (the default, lockstep) every sample is answered
    in order. The same through the executable's own loop (``own_loop``: its wait set takes them,
    the executor only serves the rest)."""
    ctx, exe, add = graph
    ctl = add(_controller(ctx, newest_sample_only=newest, own_loop=own_loop))
    if own_loop:
        real = exe

        class _Loop:  # spin_until's executor: the node's own loop turn, as run_node calls it
            @staticmethod
            def spin_once(timeout_sec=None):  # noqa: ARG004 - spin_until passes it by name
                ctl.spin_once(real)

        exe = _Loop()
    probe = add(Probe(ctx))
    _connected(exe, probe, ctl)
    states, sps = open_loop_samples(8, SESSION)
    for sp in sps:
        ctl._on_setpoint(sp)  # every setpoint in the buffer before any sample
    for st in states:
        probe.pub_state.publish(st)
    time.sleep(1.0)  # no spin: the 8 samples queue up in the controller's reader (depth 10)
    spin_until(exe, lambda: len(probe.commands) >= (1 if newest else 8))
    end = time.monotonic() + 0.5
    while time.monotonic() < end:  # nothing more comes
        exe.spin_once(timeout_sec=0.02)
    if newest:
        assert [m.step for m in probe.commands] == [7]
        assert (ctl.samples, ctl.skipped_samples) == (1, 7)
        assert ctl.history()["step"].tolist() == [7]
    else:
        assert [m.step for m in probe.commands] == list(range(8))
        assert (ctl.samples, ctl.skipped_samples) == (8, 0)
    assert all(m.session == SESSION for m in probe.commands)
