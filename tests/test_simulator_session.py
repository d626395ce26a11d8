"""The simulator keeps to its own controller (session, required subscribers, summary, start), one
process, a private rclpy.Context, every loop bounded:

* the session token: drawn per run, non-zero, in every ActuatorState; commands with another or no
  session are refused (counted, logged with the running count) and never act on the plant;
* a second publisher on the command topic is found on the graph and named (status, summary);
* stale-step commands (a step already passed) are counted and logged;
* required_subscribers holds the start until the named node subscribes to every topic, and a
  start that never comes stops after command_timeout naming who is missing;
* realtime holds the start state (no step, /clock at 0, sample 0 re-sent) until step 0 is
  answered, then runs; the summary JSON says so.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
import pytest
from graph_support import spin_until
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, SimulatorStatus, TorqueCommand
from rrr3_sim.simulator_node import SimulatorNode, draw_session, subscriber_matches

GOOD = [1.0, 0.5, -0.5]
#: every topic the simulator publishes, with its type
SIM_TOPICS = (("/clock", ClockMsg), ("/actuators/state", ActuatorState),
              ("/platform/state", PlatformState), ("/disturbance", Disturbance),
              ("/joint_states", JointState), ("/simulator/status", SimulatorStatus))


def spin_for(exe, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        exe.spin_once(timeout_sec=0.01)


class EchoController(Node):
    """Answers each ActuatorState with GOOD torques, echoing step, stamp and session (what the
    real controller does); optionally also sends a duplicate of the previous answer (a stale
    step), and answers nothing while ``silent``. Collects statuses, /clock stamps and /rosout."""

    def __init__(self, ctx, name="echo_controller", stale_duplicates=False, namespace=""):
        super().__init__(name, context=ctx, namespace=namespace)
        self.pub = self.create_publisher(TorqueCommand, "actuators/command", 10)
        self.create_subscription(ActuatorState, "actuators/state", self._on_state, 10)
        self.states: list[Any] = []
        self.statuses: list[Any] = []
        self.clocks: list[Any] = []
        self.logs: list[Any] = []
        self.create_subscription(SimulatorStatus, "simulator/status", self.statuses.append, 100)
        self.create_subscription(ClockMsg, "clock", self.clocks.append, 100)
        self.create_subscription(Log, "/rosout", self.logs.append, 100)
        self.stale_duplicates = stale_duplicates
        self.silent = False
        self.duplicates_sent = 0
        self._prev = None

    def _on_state(self, msg):
        self.states.append(msg)
        if self.silent:
            return
        cmd = TorqueCommand()
        cmd.header.stamp = msg.header.stamp
        cmd.step = msg.step
        cmd.session = msg.session
        cmd.effort = list(GOOD)
        if self.stale_duplicates and self._prev is not None and self._prev.step < msg.step:
            self.pub.publish(self._prev)  # the answer to the previous sample once more
            self.duplicates_sent += 1
        self.pub.publish(cmd)
        self._prev = cmd

    def lines(self, text):
        return [m.msg for m in self.logs if m.name == "simulator" and text in m.msg]


class StrayPublisher(Node):
    """A second publisher on the command topic: on every sample, a huge torque for that step with
    a wrong session (``session_offset`` != 0 from the true one) or none (session 0)."""

    def __init__(self, ctx, name="stray_publisher", session_offset=None):
        super().__init__(name, context=ctx)
        self.pub = self.create_publisher(TorqueCommand, "/actuators/command", 10)
        self.create_subscription(ActuatorState, "/actuators/state", self._on_state, 10)
        self.offset = session_offset
        self.sent = 0

    def _on_state(self, msg):
        cmd = TorqueCommand()
        cmd.header.stamp = msg.header.stamp
        cmd.step = msg.step
        cmd.session = 0 if self.offset is None else (msg.session + self.offset) % 2 ** 64
        cmd.effort = [150.0, -150.0, 150.0]
        self.pub.publish(cmd)
        self.sent += 1


def _sim(ctx, **params) -> SimulatorNode:
    return SimulatorNode(context=ctx, keep_history=True,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def _matched(x) -> bool:
    """A publisher with a subscriber, or a subscription with a publisher."""
    if hasattr(x, "get_subscription_count"):
        return x.get_subscription_count() > 0
    return x.get_publisher_count() > 0


def _wait_matched(exe, pubs_subs, bound_s=10.0):
    spin_until(exe, lambda: all(_matched(x) for x in pubs_subs), bound_s, "discovery")


# ---------------------------------------------------------------------------------- session
def test_the_session_is_random_non_zero_and_in_every_sample(graph):
    ctx, exe, add = graph
    tokens = {draw_session() for _ in range(200)}
    assert len(tokens) == 200 and 0 not in tokens and all(0 < t < 2 ** 64 for t in tokens)
    sim = add(_sim(ctx, duration=0.02, status_decimation=1000))
    ctl = add(EchoController(ctx))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.session != 0
    spin_until(exe, lambda: len(ctl.states) >= 20, 5.0, "the samples")
    assert {m.session for m in ctl.states} == {sim.session}
    other = _sim(ctx, duration=0.02)
    try:
        assert other.session != sim.session  # a second run draws its own
    finally:
        other.destroy_node()


@pytest.mark.parametrize("offset", [None, 1], ids=["no_session", "wrong_session"])
def test_commands_of_another_session_are_refused_counted_logged_and_never_applied(graph, tmp_path,
                                                                                   offset):
    """A stray publisher answers every sample too (a huge torque, the right step, no or a wrong
    session): every one of its commands is refused and counted, the plant only ever gets the
    paired controller's torque, the log names the count; its node is reported as an intruder in
    the status, the summary and the log."""
    ctx, exe, add = graph
    summary = tmp_path / "summary.json"
    sim = add(_sim(ctx, duration=0.3, status_decimation=1000, intruder_check_period=0.05,
                   summary_path=str(summary)))
    ctl = add(EchoController(ctx))
    spin_until(exe, lambda: sim.plant.step_index >= 20, 30.0, "paired and running")
    stray = add(StrayPublisher(ctx, session_offset=offset))  # a stray joins mid-run
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.error is None, sim.error
    # every stray command that arrived while the run was on (its answer to the last sample may
    # come after the end)
    spin_until(exe, lambda: sim.refused_commands >= stray.sent - 1, 5.0, "the stray commands")
    assert stray.sent - 1 <= sim.refused_commands <= stray.sent
    assert stray.sent >= 100, stray.sent  # it answered most samples after it joined
    h = sim.history()
    assert len(h["t"]) == 300 and np.all(h["applied_torque"] == GOOD)  # never the stray's torque
    assert sim.rejected_commands == 0 and sim.stale_commands == 0
    spin_until(exe, lambda: ctl.lines("refused a torque command"), 5.0, "the refusal log line")
    first = ctl.lines("refused a torque command")[0]
    wrong = 0 if offset is None else sim.session + 1
    assert "refused so far" in first and f"session {wrong} " in first
    # the graph check names the second publisher (and only it: the echo controller is paired)
    assert sim.intruders == ["/stray_publisher"], sim.intruders
    assert sim.command_publishers == ["/echo_controller", "/stray_publisher"]
    # the log line travels on /rosout: awaited (bounded), as the other log lines here
    spin_until(exe, lambda: ctl.lines("intruder(s) /stray_publisher"), 5.0, "the intruder log line")
    spin_until(exe, lambda: any(s.intruders for s in ctl.statuses), 5.0, "a status with intruders")
    assert [list(s.intruders) for s in ctl.statuses if s.intruders][-1] == ["/stray_publisher"]
    data = json.loads(summary.read_text())
    assert data["intruders"] == ["/stray_publisher"] and data["done"] is True
    assert data["session"] == sim.session and data["steps"] == 300
    assert data["refused_commands"] == sim.refused_commands


def test_two_publishers_at_the_first_command_are_both_reported(graph):
    """A stray publishing from the start: which one echoes the session is unknown to the graph
    (rclpy's message info names no publisher), so both are reported and the run goes on with
    the stray's commands refused."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.05, status_decimation=1000, intruder_check_period=0.02))
    add(EchoController(ctx))
    stray = add(StrayPublisher(ctx, "early_stray"))
    _wait_matched(exe, [sim._sub_cmd, stray.pub])
    spin_until(exe, lambda: len(sim.command_publishers) == 2, 10.0, "both publishers on the graph")
    assert sim.intruders == []  # no verdict before the first command of this session
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.refused_commands >= 1, (sim.error, sim.refused_commands)
    assert sim.intruders == ["/early_stray", "/echo_controller"]
    assert np.all(sim.history()["applied_torque"] == GOOD)


def test_a_nameless_intruder_is_reported_then_listed_once_under_its_name(graph):
    """A writer whose node the graph does not name yet (rmw's _NODE_NAME_UNKNOWN_) gets no
    verdict for UNNAMED_CHECKS checks, is then reported as it is, and is followed by its endpoint
    gid: once that writer is named, the placeholder goes and the name gets its own verdict (a
    slow machine's discovery, seen in a fresh-clone run: the summary listed both). Four orders of
    discovery: named a new intruder; named as one already listed; named as the paired controller
    (a restarted controller's new writer); gone without a name while another intruder comes.
    The graph is the real one with get_publishers_info_by_topic's answers replaced."""
    from types import SimpleNamespace

    from rrr3_sim.simulator_node import UNNAMED_CHECKS

    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=60.0, status_decimation=1000, intruder_check_period=0.02))
    ctl = add(EchoController(ctx))
    spin_until(exe, lambda: sim.plant.step_index >= 5 and sim._paired == "/echo_controller",
               30.0, "paired and running")
    placeholder = "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"

    def writer(gid, name=None):
        if name is None:
            return SimpleNamespace(endpoint_gid=[gid] * 16, node_name="_NODE_NAME_UNKNOWN_",
                                   node_namespace="_NODE_NAMESPACE_UNKNOWN_")
        return SimpleNamespace(endpoint_gid=[gid] * 16, node_name=name, node_namespace="/")

    echo = writer(1, "echo_controller")
    seen: dict[str, Any] = {"infos": [echo], "checks": 0}

    def fake_infos(_topic):
        seen["checks"] += 1
        return list(seen["infos"])

    def graph_shows(*infos, checks=2):
        seen["infos"] = [echo, *infos]
        n = seen["checks"]
        spin_until(exe, lambda: seen["checks"] >= n + checks, 10.0, "the graph checks")

    sim.get_publishers_info_by_topic = fake_infos
    # 1. nameless for too long: reported as it is; then named: the name replaces it
    graph_shows(writer(2), checks=UNNAMED_CHECKS + 2)
    assert sim.intruders == [placeholder]
    graph_shows(writer(2, "stray"))
    assert sim.intruders == ["/stray"], sim.intruders
    spin_until(exe, lambda: ctl.lines("intruder(s) /stray"), 5.0, "the intruder log line")
    # 2. a second writer of /stray, nameless for too long, then named /stray: listed once
    graph_shows(writer(2, "stray"), writer(3), checks=UNNAMED_CHECKS + 2)
    assert sim.intruders == ["/stray", placeholder]
    graph_shows(writer(2, "stray"), writer(3, "stray"))
    assert sim.intruders == ["/stray"], sim.intruders
    # 3. the paired controller's new writer (a restart), nameless for too long, then named
    graph_shows(writer(2, "stray"), writer(4), checks=UNNAMED_CHECKS + 2)
    assert sim.intruders == ["/stray", placeholder]
    graph_shows(writer(2, "stray"), writer(4, "echo_controller"))
    assert sim.intruders == ["/stray", "/echo_controller"], sim.intruders  # two under its name
    # 4. a nameless writer reported, gone without a name, another intruder named: both listed
    graph_shows(writer(5), checks=UNNAMED_CHECKS + 2)
    assert sim.intruders == ["/stray", "/echo_controller", placeholder]
    graph_shows(writer(6, "other"))
    assert sim.intruders == ["/stray", "/echo_controller", placeholder, "/other"], sim.intruders
    assert not sim.stopped and sim.error is None


def test_stale_step_commands_are_counted_and_logged(graph):
    """A controller that sends every answer twice (the second one arrives when the simulator has
    moved on: a stale step) in lockstep: each duplicate is counted as stale and logged; the run is
    unchanged (one step per answer)."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.1, status_decimation=1000))
    ctl = add(EchoController(ctx, stale_duplicates=True))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done
    spin_until(exe, lambda: sim.stale_commands == ctl.duplicates_sent, 5.0, "the stale count")
    assert ctl.duplicates_sent >= 90 and sim.rejected_commands == 0 and sim.refused_commands == 0
    assert np.all(sim.history()["applied_torque"] == GOOD) and len(sim.history()["t"]) == 100
    spin_until(exe, lambda: ctl.lines("stale so far"), 5.0, "the stale log line")
    spin_until(exe, lambda: any(s.message.startswith("done") for s in ctl.statuses), 5.0)
    final = [s for s in ctl.statuses if s.message.startswith("done")][-1]
    assert final.stale_commands == ctl.duplicates_sent and final.refused_commands == 0


def test_a_namespace_moves_every_simulator_topic_and_two_cells_keep_apart(graph):
    """Relative topic names: '-r __ns:=/cell2' puts every topic of the simulator under
    /cell2; a cell in / and one in /cell2 run side by side on one domain, each refusing nothing
    (nothing of the other cell reaches it) and naming no intruder."""
    ctx, exe, add = graph
    sim2 = add(SimulatorNode(context=ctx, keep_history=True, cli_args=["--ros-args", "-r",
                                                                       "__ns:=/cell2"],
                             parameter_overrides=[Parameter("duration", value=0.05),
                                                  Parameter("intruder_check_period", value=0.02)]))
    names = sorted(p.topic_name for p in sim2._publishers_all) + [sim2._sub_cmd.topic_name]
    assert names == ["/cell2/actuators/state", "/cell2/clock", "/cell2/disturbance",
                     "/cell2/joint_states", "/cell2/platform/state", "/cell2/simulator/status",
                     "/cell2/actuators/command"]
    sim1 = add(_sim(ctx, duration=0.05, intruder_check_period=0.02))
    assert sim1._sub_cmd.topic_name == "/actuators/command"
    add(EchoController(ctx, "controller"))
    add(EchoController(ctx, "controller", namespace="/cell2"))
    spin_until(exe, lambda: sim1.stopped and sim2.stopped)
    for sim, ns in ((sim1, ""), (sim2, "/cell2")):
        assert sim.done and sim.refused_commands == 0 and sim.intruders == []
        assert sim.command_publishers == [f"{ns}/controller"]
        assert np.all(sim.history()["applied_torque"] == GOOD)
    assert sim1.session != sim2.session


# ---------------------------------------------------------------------------------- start-up
def test_required_subscriber_names_match_as_documented():
    assert subscriber_matches("recorder", "/", "recorder")
    assert subscriber_matches("recorder", "/cell2", "recorder")
    assert not subscriber_matches("recorder", "/", "recorder2")
    assert subscriber_matches("/cell2/recorder", "/cell2", "recorder")
    assert not subscriber_matches("/cell2/recorder", "/", "recorder")
    assert subscriber_matches("/recorder", "/", "recorder")
    assert not subscriber_matches("/recorder", "/cell2", "recorder")


@pytest.mark.parametrize("timing", ["lockstep", "realtime"])
def test_required_subscribers_hold_the_start_until_the_named_node_subscribes_everything(graph,
                                                                                         timing):
    """With the controller there but the required 'late_recorder' missing, nothing is stepped
    and the log names who is missing; a node of that name subscribing to five of the six topics
    is not enough; the sixth subscription starts the run."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, timing=timing, duration=0.05, status_decimation=1000,
                   required_subscribers=["late_recorder"], command_timeout=30.0,
                   resend_period=0.02, watchdog_timeout=1.0))
    ctl = add(EchoController(ctx))
    _wait_matched(exe, [sim._pub_state])
    spin_for(exe, 0.5)
    assert not sim.started and sim.plant.step_index == 0 and not ctl.states
    spin_until(exe, lambda: ctl.lines("waiting"), 5.0, "the waiting log line")
    line = ctl.lines("waiting")[0]
    assert "late_recorder on /clock" in line and "late_recorder on /simulator/status" in line
    rec = add(Node("late_recorder", context=ctx))
    subs = [rec.create_subscription(t, n, lambda _m: None, 10) for n, t in SIM_TOPICS[:-1]]
    _wait_matched(exe, subs)
    spin_for(exe, 0.3)
    assert not sim.started, "started with /simulator/status not subscribed by late_recorder"
    assert sim.missing_subscribers() == ["late_recorder on /simulator/status"]
    subs.append(rec.create_subscription(SimulatorStatus, "/simulator/status", lambda _m: None, 10))
    spin_until(exe, lambda: sim.stopped, 30.0, "the run")
    assert sim.done and sim.error is None, sim.error
    assert sim.missing_subscribers() == []


def test_a_required_subscriber_that_never_comes_stops_the_start_naming_it(graph, tmp_path):
    ctx, exe, add = graph
    summary = tmp_path / "s.json"
    sim = add(_sim(ctx, duration=1.0, required_subscribers=["/cell9/recorder"],
                   command_timeout=0.5, resend_period=0.05, summary_path=str(summary)))
    add(EchoController(ctx))
    spin_until(exe, lambda: sim.stopped, 20.0, "the stop")
    assert not sim.done and not sim.started
    assert "not started" in sim.error and "/cell9/recorder on /actuators/state" in sim.error
    data = json.loads(summary.read_text())
    assert data["done"] is False and data["error"] == sim.error and data["steps"] == 0
    assert data["wall_time"] is None and data["started"] is False


@pytest.mark.parametrize("timing", ["lockstep", "realtime"])
def test_start_wait_timeout_bounds_the_start_up_wait_instead_of_command_timeout(graph, timing):
    """start_wait_timeout > 0 replaces command_timeout as the bound of the start-up wait (here
    for a required /clock subscriber that never comes), in both timings; the message names it."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, timing=timing, duration=1.0, required_clock_subscribers=["never_clk"],
                   command_timeout=30.0, start_wait_timeout=0.5, resend_period=0.05))
    add(EchoController(ctx))
    spin_until(exe, lambda: sim.stopped, 20.0, "the stop")  # within 20 s, not command_timeout's 30
    assert not sim.started
    assert "within start_wait_timeout = 0.5 s" in sim.error, sim.error
    assert "required_clock_subscribers never_clk on /clock" in sim.error, sim.error


@pytest.mark.serial  # 1 kHz in real time: "at most a share of the steps are late"
def test_realtime_holds_the_start_state_until_step_0_is_answered(graph, tmp_path):
    """Realtime: while the controller is silent the simulator publishes sample 0 (and /clock 0)
    again every resend_period, steps nothing and trips no watchdog; the first answer to step 0
    starts the clock; the run ends done and the summary says so."""
    ctx, exe, add = graph
    summary = tmp_path / "summary.json"
    sim = add(_sim(ctx, timing="realtime", duration=0.2, resend_period=0.05,
                   command_timeout=30.0, watchdog_timeout=0.5, summary_path=str(summary)))
    ctl = add(EchoController(ctx))
    ctl.silent = True
    spin_until(exe, lambda: sim.started, 10.0, "the hold")
    spin_for(exe, 0.6)
    assert not sim.clock_running and sim.plant.step_index == 0 and sim.resends >= 5
    assert len(ctl.states) >= 5 and {m.step for m in ctl.states} == {0}
    assert ctl.clocks and {(c.clock.sec, c.clock.nanosec) for c in ctl.clocks} == {(0, 0)}
    assert sim.watchdog_trips == 0 and sim.missed_commands == 0 and sim.schedule.steps == 0
    assert any(not s.clock_running and s.message.startswith("started: holding")
               for s in ctl.statuses)
    ctl.silent = False
    spin_until(exe, lambda: sim.stopped, 30.0, "the run")
    assert sim.done and sim.error is None, sim.error
    assert sim.watchdog_trips == 0
    data = json.loads(summary.read_text())
    assert data["done"] and data["steps"] == 200 and data["clock_running"] is True
    assert data["timing"] == "realtime" and data["watchdog_trips"] == 0
    assert data["first_watchdog_trip_time"] is None
    # lateness was measured from t0 + (k + 1) dt: on this (shared) machine at most a share of
    # the steps are late, never all of them (the old count made 5000 of 5000 misses)
    assert data["lateness_p50_ms"] is not None and data["deadline_misses"] < data["steps"]
    assert 0.2 <= data["wall_time"] < 5.0 and data["real_time_factor"] > 0.04
    for key in ("missed_commands", "rejected_commands", "refused_commands", "stale_commands",
                "lateness_p99_ms", "lateness_max_ms", "error", "session", "intruders"):
        assert key in data
