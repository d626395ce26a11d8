"""Bad input and faults of the node graph, node by node (private rclpy.Context, bounded loops).

Simulator: NaN / inf / wrong-length commands over DDS (zero torque, counted, logged, keeps running),
saturation, missing controller in lockstep (clear stop), silent controller in realtime (watchdog,
zero torque).
Controller: pairing independent of arrival order, never a non-finite torque, unknown mode refused.
Trajectory: an unreachable path is refused. Parameters: descriptors, read-only, bounds.
"""

from __future__ import annotations

import re
import time
from typing import Any

import numpy as np
import pytest
from graph_support import open_loop_samples, spin_until
from rcl_interfaces.msg import Log
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rrr3_common.errors import ParameterSpecError
from rrr3_common.qos import setpoint_qos
from rrr3_common.stamps import stamp_ns
from rrr3_control.controller_node import ControllerNode
from rrr3_control.errors import TrajectoryError, UnknownModeError
from rrr3_control.registry import mode_names
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_control.trajectory_node import TrajectoryNode
from rrr3_msgs.msg import ActuatorState, CartesianSetpoint, SimulatorStatus, TorqueCommand
from rrr3_sim.simulator_node import SimulatorNode


class FakeController(Node):
    """Answers each ActuatorState with ``answer(step)`` (a list of floats, any length) or stays
    silent (None), over a real publisher; collects the simulator's statuses and /rosout lines."""

    def __init__(self, ctx, answer):
        super().__init__("fake_controller", context=ctx)
        self.answer = answer
        self.pub = self.create_publisher(TorqueCommand, "/actuators/command", 10)
        self.sub = self.create_subscription(ActuatorState, "/actuators/state", self._on_state, 10)
        self.statuses: list[Any] = []
        self.create_subscription(SimulatorStatus, "/simulator/status", self.statuses.append, 100)
        self.logs: list[Any] = []
        self.create_subscription(Log, "/rosout", self.logs.append, 100)

    def _on_state(self, msg):
        tau = self.answer(msg.step)
        if tau is None:
            return
        cmd = TorqueCommand()  # field checks on: NaN and inf are valid float64 values
        cmd.header.stamp = msg.header.stamp
        cmd.step = msg.step
        cmd.session = msg.session  # the run token the simulator announces
        cmd.effort = [float(v) for v in tau]
        self.pub.publish(cmd)


def _sim(ctx, **params) -> SimulatorNode:
    return SimulatorNode(context=ctx, keep_history=True,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


# ---------------------------------------------------------------------------------- simulator
def test_bad_commands_give_zero_torque_are_counted_and_the_run_goes_on(graph):
    """Wrong length (2, 4 and 0 values), NaN and inf commands published over DDS (effort is an
    unbounded float64[]): each is rejected (counted, logged), zero torque for that step, and the run
    goes on to its end; a saturating one is clipped and reported."""
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.03, status_decimation=1000))
    bad = {3: [1.0, 2.0], 5: [np.nan, 0.0, 0.0], 7: [1.0, 2.0, 3.0, 4.0], 9: [0.0, np.inf, 0.0],
           11: []}
    good = [1.0, 0.5, -0.5]
    answers = {**bad, 12: [500.0, 0.0, -500.0]}
    fake = add(FakeController(ctx, lambda k: answers.get(k, good)))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.error is None
    spin_until(exe, lambda: any(m.message.startswith("done") for m in fake.statuses), bound_s=5.0)
    final = [m for m in fake.statuses if m.message.startswith("done")][0]
    assert (final.rejected_commands, final.saturated_steps, final.step) == (len(bad), 1, 30)
    assert any(m.saturated and m.step == 13 for m in fake.statuses)  # published when it changed
    h = sim.history()
    assert len(h["t"]) == 30
    assert sim.rejected_commands == len(bad)
    assert np.all(h["applied_torque"][sorted(bad)] == 0.0)
    assert np.array_equal(h["applied_torque"][12], [200.0, 0.0, -200.0])  # clipped to the limit
    assert sim.plant.saturated_steps == 1 and h["saturated"][12] and h["saturated"].sum() == 1
    others = [k for k in range(30) if k not in answers]
    assert np.all(h["applied_torque"][others] == good)
    # logged (throttled to one line a second: the first rejection of this burst is the line)
    spin_until(exe, lambda: any("rejected torque command" in m.msg for m in fake.logs), bound_s=5.0)
    lines = [m for m in fake.logs if "rejected torque command" in m.msg]
    assert lines[0].name == "simulator" and lines[0].level == Log.WARN
    assert "step 3 (2 values instead of 3: [1.0, 2.0])" in lines[0].msg
    assert "zero torque for that step (1 rejected so far)" in lines[0].msg


@pytest.mark.parametrize("effort, why", [([1.0, 2.0], "2 values instead of 3"),
                                         ([1.0, 2.0, 3.0, 4.0], "4 values instead of 3"),
                                         ([np.nan, 1.0, 1.0], "NaN or inf"),
                                         ([1.0, 1.0, -np.inf], "NaN or inf")])
def test_each_kind_of_bad_command_is_logged_with_its_reason(graph, effort, why):
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=0.01, status_decimation=1000))
    fake = add(FakeController(ctx, lambda k: effort if k == 4 else [0.2, 0.2, 0.2]))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done and sim.rejected_commands == 1
    assert np.all(sim.history()["applied_torque"][4] == 0.0)
    assert np.all(sim.history()["applied_torque"][5:] == 0.2)  # and it goes on
    spin_until(exe, lambda: any("rejected torque command" in m.msg for m in fake.logs), bound_s=5.0)
    assert any(f"step 4 ({why}" in m.msg for m in fake.logs if m.name == "simulator")


@pytest.mark.parametrize("subscriber", [False, True])
def test_lockstep_without_controller_stops_with_a_clear_error(graph, subscriber):
    ctx, exe, add = graph
    sim = add(_sim(ctx, duration=1.0, command_timeout=0.3, resend_period=0.05))
    if subscriber:
        fake = add(FakeController(ctx, lambda _k: None))  # listens, never answers
    spin_until(exe, lambda: sim.stopped, bound_s=20.0)
    assert not sim.done
    assert "no command for step 0" in sim.error and "is the controller running" in sim.error
    assert (("a subscriber exists" if subscriber
             else "nothing subscribes to /actuators/state") in sim.error)
    if subscriber:
        assert sim.resends >= 1
        spin_until(exe, lambda: any(s.message.startswith("stopped:") for s in fake.statuses),
                   bound_s=5.0)


def test_realtime_silent_controller_trips_the_watchdog_to_zero_torque(graph):
    ctx, exe, add = graph
    sim = add(_sim(ctx, timing="realtime", duration=0.25, watchdog_timeout=0.02))
    add(FakeController(ctx, lambda k: [2.0, 0.0, 0.0] if k < 40 else None))
    spin_until(exe, lambda: sim.stopped)
    assert sim.done
    tau = sim.history()["applied_torque"]
    assert np.any(tau[:60, 0] == 2.0)  # commands were applied while they came
    assert np.all(tau[-20:] == 0.0)  # silence: zero torque
    assert sim.watchdog_tripped
    assert sim.missed_commands > 0


# ---------------------------------------------------------------------------------- controller
def _controller(ctx, **params) -> ControllerNode:
    return ControllerNode(context=ctx, keep_history=True,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_pairing_by_stamp_does_not_depend_on_arrival_order(graph):
    ctx, _, _ = graph
    states, sps = open_loop_samples(15)
    orders: dict[str, list[tuple[Any, ...]]] = {
        "setpoint_first": [(sps[k], states[k]) for k in range(len(states))],
        "sample_first": [(states[k], sps[k]) for k in range(len(states))],
        "all_setpoints_first": [(sp,) for sp in sps] + [(st,) for st in states],
    }
    torques = {}
    for name, order in orders.items():
        ctl = _controller(ctx)
        for group in order:
            for msg in group:
                (ctl._on_setpoint if isinstance(msg, CartesianSetpoint) else ctl._on_state)(msg)
        h = ctl.history()
        assert list(h["step"]) == list(range(len(states))), name
        assert not h["setpoint_stale"].any()
        torques[name] = h["torque"]
        ctl.destroy_node()
    assert np.array_equal(torques["setpoint_first"], torques["sample_first"])
    assert np.array_equal(torques["setpoint_first"], torques["all_setpoints_first"])
    assert np.any(torques["setpoint_first"] != 0.0)


def test_the_controller_never_publishes_a_non_finite_torque(graph):
    ctx, exe, add = graph
    ctl = add(_controller(ctx))
    got: list[Any] = []
    probe = add(Node("probe", context=ctx))
    probe.create_subscription(TorqueCommand, "/actuators/command", got.append, 100)
    pub_s = probe.create_publisher(ActuatorState, "/actuators/state", 10)
    # transient local
    pub_sp = probe.create_publisher(CartesianSetpoint, "/setpoint", setpoint_qos(10))
    spin_until(exe, lambda: pub_s.get_subscription_count() and pub_sp.get_subscription_count()
               and ctl._pub_cmd.get_subscription_count())
    states, sps = open_loop_samples(6)
    states[3].position[:] = [np.nan, 0.0, 0.0]
    states[4].velocity[:] = [np.inf, 0.0, 0.0]
    for st, sp in zip(states, sps, strict=True):
        pub_sp.publish(sp)
        pub_s.publish(st)
        n = len(got)
        spin_until(exe, lambda n=n: len(got) > n, bound_s=10.0)
    assert [m.step for m in got] == list(range(6))
    assert all(np.all(np.isfinite(m.effort)) for m in got)
    assert ctl.controller.rejected_inputs == 2
    assert np.array_equal(got[3].effort, got[2].effort)  # the last good torque is held


def test_an_unknown_mode_is_refused_with_the_valid_ones(graph):
    ctx, _, add = graph
    # the registry's modes (the built-ins and any installed plug-in), not a list written out
    valid = f"valid modes: {', '.join(mode_names())}"
    assert {"flrac", "flrac_aafc", "flrac_afc", "rac", "rac_aafc", "rac_afc"} <= set(mode_names())
    with pytest.raises(UnknownModeError, match=re.escape(valid)):
        _controller(ctx, mode="pid")
    ctl = add(_controller(ctx, mode="rac"))
    res = ctl.set_parameters([Parameter("mode", value="fuzzy")])[0]
    assert not res.successful
    assert valid in res.reason
    assert ctl.controller.mode == "rac"
    assert ctl.set_parameters([Parameter("mode", value="flrac")])[0].successful
    assert ctl.controller.mode == "flrac"


# ---------------------------------------------------------------------------------- trajectory
def test_the_trajectory_node_refuses_an_unreachable_path(graph):
    ctx, _, _ = graph
    with pytest.raises(TrajectoryError,
                       match="refuses to start.*not reachable|refuses to start.*margin"):
        TrajectoryNode(context=ctx, parameter_overrides=[Parameter("amplitude", value=0.7)])


@pytest.mark.parametrize("jump_s", [10.0, 1.7e9])  # a garbage stamp; a system-time clock
def test_a_clock_jump_publishes_one_window_not_every_setpoint_in_between(graph, jump_s):
    """/clock jumping far ahead: the node skips to the window of the new time (at most ``depth``
    setpoints for that message), counts the jump and warns; then it goes on normally."""
    from rosgraph_msgs.msg import Clock as ClockMsg

    ctx, exe, add = graph
    traj = add(TrajectoryNode(context=ctx,
                              parameter_overrides=[Parameter("lookahead", value=0.01)]))
    got: list[Any] = []
    probe = add(Node("jump_probe", context=ctx))
    probe.create_subscription(CartesianSetpoint, "/setpoint", got.append, setpoint_qos(100))
    assert (traj.published, traj.depth) == (11, 18)
    spin_until(exe, lambda: len(got) == 11)  # matched, the start window in (transient local)
    clock = ClockMsg()
    clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns(jump_s), 10**9)
    t0 = time.monotonic()
    traj._on_clock(clock)
    assert time.monotonic() - t0 < 1.0
    assert traj.published == 11 + traj.depth and traj.clock_jumps == 1
    last = int(round((jump_s + 0.01) / 1e-3))
    assert traj.skipped == last - traj.depth + 1 - 11
    # the writer keeps `depth` messages: take the burst before the next one (reliable, keep last)
    spin_until(exe, lambda: len(got) >= 11 + traj.depth)
    clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns(jump_s + 2e-3), 10**9)
    traj._on_clock(clock)  # the next step: two new setpoints, no new jump
    assert traj.published == 11 + traj.depth + 2 and traj.clock_jumps == 1
    spin_until(exe, lambda: len(got) >= 11 + traj.depth + 2)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps[:11] == [stamp_ns(j * 1e-3) for j in range(11)]
    assert stamps[11:] == [stamp_ns(j * 1e-3) for j in range(last - traj.depth + 1, last + 3)]


@pytest.mark.parametrize("max_catch_up", [1.0, 0.05])
def test_a_clock_burst_publishes_every_setpoint_a_clock_jump_only_the_window(graph, max_catch_up):
    """/clock advancing 100 steps at once (a CPU-starved trajectory takes several ticks together,
    or its keep-last reader dropped some): with max_catch_up 1 s that is a burst, every setpoint
    in between is published (``caught_up``), no jump; with max_catch_up 0.05 s (50 setpoints) the
    same advance is a jump (only the window). A 10 s advance is a jump either way."""
    from rosgraph_msgs.msg import Clock as ClockMsg

    ctx, exe, add = graph
    traj = add(TrajectoryNode(context=ctx, parameter_overrides=[
        Parameter("lookahead", value=0.01), Parameter("max_catch_up", value=max_catch_up)]))
    got: list[Any] = []
    probe = add(Node("burst_probe", context=ctx))
    probe.create_subscription(CartesianSetpoint, "/setpoint", got.append, setpoint_qos(1000))
    assert (traj.published, traj.depth) == (11, 18)
    assert traj.history_depth >= 1000  # deeper than the window: repairs of a starved reader
    spin_until(exe, lambda: len(got) == 11)
    clock = ClockMsg()
    clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns(0.1), 10**9)
    traj._on_clock(clock)  # horizon 0.11 s: setpoints 11..110, 100 of them, > depth 18
    if max_catch_up == 1.0:
        assert (traj.published, traj.caught_up, traj.clock_jumps, traj.skipped) == (111, 1, 0, 0)
        spin_until(exe, lambda: len(got) >= 111)
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
        assert stamps == [stamp_ns(j * 1e-3) for j in range(111)]
    else:
        assert (traj.published, traj.caught_up, traj.clock_jumps) == (11 + 18, 0, 1)
        assert traj.skipped == 100 - 18
    before = traj.published
    clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns(10.0), 10**9)
    traj._on_clock(clock)  # 10 s ahead: a jump whatever max_catch_up (<= 1 s here)
    assert traj.published == before + traj.depth
    assert traj.clock_jumps == (1 if max_catch_up == 1.0 else 2)


def test_the_trajectory_node_publishes_the_lookahead_window_on_the_grid(graph):
    ctx, exe, add = graph
    traj = add(TrajectoryNode(context=ctx,
                              parameter_overrides=[Parameter("lookahead", value=0.01)]))
    assert traj.published == 11  # t = 0 .. 10 ms at 1 kHz
    got: list[Any] = []
    probe = add(Node("late_joiner", context=ctx))
    probe.create_subscription(CartesianSetpoint, "/setpoint", got.append, setpoint_qos(100))
    spin_until(exe, lambda: len(got) == 11)  # transient local: a late joiner gets the window
    ref = ButterflyTrajectory(load_trajectory_params())
    for j, m in enumerate(got):
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(stamp_ns(j * 1e-3), 10**9)
        assert np.array_equal(m.pose, ref.setpoint(j * 1e-3).pose)


def test_the_trajectory_own_loop_publishes_the_same_stream_from_its_wait_set(graph):
    """Real time across processes (``own_loop``): the node takes /clock from a wait set of its
    own, at most every ``wake_period`` (queued ticks together; the executor only gets a turn
    every 10 ms), driven by its own spin_once alone: 30 ticks sent at once publish every grid
    setpoint up to the last tick + lookahead, in order, equal to the path; a wake_period not below
    lookahead / 2 is refused."""
    from rosgraph_msgs.msg import Clock as ClockMsg

    from rrr3_common.qos import GRAPH_QOS

    ctx, exe, add = graph
    with pytest.raises(TrajectoryError, match="wake_period"):
        TrajectoryNode(context=ctx, parameter_overrides=[
            Parameter("own_loop", value=True), Parameter("lookahead", value=0.01),
            Parameter("wake_period", value=0.005)])
    traj = add(TrajectoryNode(context=ctx, parameter_overrides=[
        Parameter("own_loop", value=True), Parameter("lookahead", value=0.02),
        Parameter("wake_period", value=0.005), Parameter("marker_rate", value=0.0)]))
    got: list[Any] = []
    probe = add(Node("own_loop_probe", context=ctx))
    probe.create_subscription(CartesianSetpoint, "/setpoint", got.append, setpoint_qos(1000))
    pub = probe.create_publisher(ClockMsg, "/clock", GRAPH_QOS)
    spin_until(exe, lambda: len(got) == 21 and pub.get_subscription_count() == 1)
    for k in range(1, 31):  # 1 .. 30 ms at once: the node's keep-last-10 reader keeps the last 10
        clock = ClockMsg()
        clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns(k * 1e-3), 10**9)
        pub.publish(clock)
    deadline = time.monotonic() + 20.0
    while traj.published < 51:  # horizon 30 ms + 20 ms: setpoints 0 .. 50
        assert time.monotonic() < deadline, f"published {traj.published} of 51"
        traj.spin_once(exe)  # the executable's loop turn (run_node's spin_once)
    spin_until(exe, lambda: len(got) >= 51)
    ref = ButterflyTrajectory(load_trajectory_params())
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got] == \
        [stamp_ns(j * 1e-3) for j in range(51)]
    assert all(np.array_equal(m.pose, ref.setpoint(j * 1e-3).pose) for j, m in enumerate(got))
    assert traj.clock_jumps == 0 and traj.skipped == 0


# ---------------------------------------------------------------------------------- parameters
def test_parameters_have_descriptors_units_bounds_and_read_only(graph):
    ctx, _, add = graph
    sim = add(_sim(ctx))
    d = sim.describe_parameters(["dt", "robot.l1", "timing", "torque_limit"])
    assert (d[0].read_only and "[s]" in d[0].description
            and d[0].floating_point_range[0].to_value == 1.0)
    assert d[1].read_only and "[m]" in d[1].description
    assert "lockstep" in d[2].description and d[2].read_only
    assert "[N m]" in d[3].description
    assert not sim.set_parameters([Parameter("dt", value=0.002)])[0].successful
    # one source of truth: every PlantConfig field is a parameter with the YAML's value
    import dataclasses

    from rrr3_sim.plant import PlantConfig, load_plant_config

    yaml_cfg = load_plant_config()
    for f in dataclasses.fields(PlantConfig):
        if f.name not in ("disturbance", "initial_pose"):
            assert sim.has_parameter(f.name), f.name
            assert getattr(sim.plant_config, f.name) == getattr(yaml_cfg, f.name), f.name
    assert sim.get_parameter("initial_pose").value == pytest.approx(list(sim.robot.home_pose))
    home = [sim.robot.home_pose[0] + 0.01, sim.robot.home_pose[1], sim.robot.home_pose[2]]
    moved = add(SimulatorNode("simulator_moved", context=ctx,
                              parameter_overrides=[Parameter("robot.home_pose", value=home)]))
    # its own home pose (the plant knows no path)
    assert moved.plant.state.pose == pytest.approx(home)
    ctl = add(_controller(ctx))
    assert not ctl.set_parameters([Parameter("setpoint_timeout", value=-1.0)])[0].successful
    assert ctl.set_parameters([Parameter("setpoint_timeout", value=0.2)])[0].successful


def test_bad_start_up_parameters_are_refused_naming_the_parameter(graph):
    ctx, _, _ = graph
    with pytest.raises(ParameterSpecError, match="afc_inertia"):
        _controller(ctx, afc_inertia=[0.1, 500.0, 0.1])  # array bounds: checked by the node
    with pytest.raises(InvalidParameterValueException, match="dt"):
        _sim(ctx, dt=5.0)  # scalar bounds: rclpy's FloatingPointRange
    with pytest.raises(ParameterSpecError, match=r"unknown parameter\(s\) \['Mode'\]"):
        _controller(ctx, Mode="rac")  # a typo is refused, not ignored
    with pytest.raises(ParameterSpecError, match=r"unknown parameter\(s\) \['durration'\]"):
        _sim(ctx, durration=1.0)
