"""Setpoints ahead of need, through the nodes (docs/processes.md, "Setpoints ahead of need").

* The trajectory node's windows (``window_rate_hz``) hold exactly the stream's setpoints, each
  once, ahead of /clock by ``window_length``; it refuses set-ups that would publish nothing or
  let the controller's buffer run dry.
* The controller answers from windows as from the stream (bit for bit), with the stream and
  windows both coming, and with windows only (``setpoint_stream`` false); a garbled window (NaN,
  wrong order, repeated and passed stamps, malformed arrays) is logged, counted and survived.
* A lockstep one-process cell on windows gives the stream's trace bit for bit, also with /clock
  decimated.

Private rclpy.Context per test (tests/conftest.py ``graph``); callbacks driven directly.
"""

from __future__ import annotations

from array import array

import numpy as np
import pytest
from graph_support import open_loop_samples, spin_until
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from rrr3_bringup.cell import run_cell
from rrr3_common.qos import setpoint_qos
from rrr3_common.stamps import msg_stamp_ns, set_stamp, stamp_ns
from rrr3_control.controller_node import ControllerNode
from rrr3_control.errors import TrajectoryError
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_control.trajectory_node import TrajectoryNode
from rrr3_msgs.msg import CartesianSetpoint, CartesianSetpointWindow
from rrr3_study.closed_loop import HARMONIC
from rrr3_study.scenario import make_scenario


def _params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


def _window(traj, grid, period=1e-3):
    """A CartesianSetpointWindow of the butterfly's setpoints at grid indices ``grid``."""
    m = CartesianSetpointWindow()
    sps = [traj.setpoint(j * period) for j in grid]
    m.stamp_ns = array("q", [stamp_ns(j * period) for j in grid])
    m.pose = array("d", np.array([s.pose for s in sps]).tobytes())
    m.velocity = array("d", np.array([s.velocity for s in sps]).tobytes())
    m.acceleration = array("d", np.array([s.acceleration for s in sps]).tobytes())
    return m


def _clock(t):
    m = Clock()
    set_stamp(m.clock, stamp_ns(t))
    return m


# ------------------------------------------------------------------------------ the trajectory
def test_the_trajectorys_windows_hold_the_streams_setpoints_once_each(graph):
    ctx, exe, add = graph
    traj = add(TrajectoryNode(context=ctx, parameter_overrides=_params(
        window_rate_hz=10.0, window_length=0.2, marker_rate=0.0, path_marker_rate=0.0)))
    probe = add(Node("window_probe", context=ctx))
    stream: list[CartesianSetpoint] = []
    windows: list[CartesianSetpointWindow] = []
    probe.create_subscription(CartesianSetpoint, "/setpoint", stream.append, setpoint_qos(1000))
    probe.create_subscription(CartesianSetpointWindow, "/setpoint/window", windows.append,
                              setpoint_qos(100))
    for k in range(0, 301, 5):  # /clock every 5 steps
        traj._on_clock(_clock(k * 1e-3))
    # the start window (0 .. 0.2 s) and one per 100 steps after it (at 0.1, 0.2, 0.3 s)
    assert (traj.windows_published, traj.window_setpoints) == (4, 501)
    assert traj.published == 351  # the stream: 0 .. 0.3 s + lookahead 0.05 s
    spin_until(exe, lambda: len(stream) == 351 and len(windows) == 4)
    stamps = [s for w in windows for s in w.stamp_ns]
    assert stamps == [stamp_ns(j * 1e-3) for j in range(501)]
    assert [msg_stamp_ns(w.header.stamp) for w in windows] == [0, stamp_ns(0.1), stamp_ns(0.2),
                                                               stamp_ns(0.3)]
    pose = np.concatenate([np.array(w.pose) for w in windows]).reshape(-1, 3)
    acc = np.concatenate([np.array(w.acceleration) for w in windows]).reshape(-1, 3)
    for j, m in enumerate(stream):
        assert msg_stamp_ns(m.header.stamp) == stamps[j]
        assert np.array(m.pose).tobytes() == pose[j].tobytes()
        assert np.array(m.acceleration).tobytes() == acc[j].tobytes()


@pytest.mark.parametrize("values, text", [
    ({"stream": False}, "nothing would be published"),
    ({"window_rate_hz": 10.0, "window_length": 0.1}, "must exceed the window period"),
    ({"window_rate_hz": 10.0, "window_length": 0.3, "own_loop": True, "wake_period": 0.2},
     "below window_length / 2"),
])
def test_the_trajectory_refuses_outputs_that_cannot_keep_ahead(graph, values, text):
    ctx, _exe, _add = graph
    with pytest.raises(TrajectoryError, match=text):
        TrajectoryNode(context=ctx, parameter_overrides=_params(**values))


# ------------------------------------------------------------------------------ the controller
def _controller(ctx, name="controller", **values):
    return ControllerNode(name, context=ctx, keep_history=True,
                          parameter_overrides=_params(**values))


@pytest.mark.parametrize("feed", ["windows", "both"])
def test_the_controller_answers_from_windows_as_from_the_stream(graph, feed):
    ctx, _exe, add = graph
    states, sps = open_loop_samples(60)
    traj = ButterflyTrajectory(load_trajectory_params())
    ref = add(_controller(ctx, "ref"))
    win = add(_controller(ctx, "win", setpoint_stream=(feed == "both")))
    assert win._sub_sp is None if feed == "windows" else win._sub_sp is not None
    for k, st in enumerate(states):
        ref._on_setpoint(sps[k])
        ref._on_state(st)
        if k % 20 == 0:  # windows of 30 setpoints every 20 steps: they overlap by 10
            win._on_window(_window(traj, range(k, k + 30)))
        if feed == "both":
            win._on_setpoint(sps[k])
        win._on_state(st)
    a, b = ref.history(), win.history()
    assert win.samples == ref.samples == 60
    for f in ("torque", "desired_pose", "desired_velocity", "pose_error"):
        assert a[f].tobytes() == b[f].tobytes(), f
    assert win.received["windows"] == 3 and win.received["window_setpoints"] == 90
    assert win.duplicate_setpoints == 20  # the overlaps; the stream replaces, never counted
    assert win.rejected_inputs == 0 and not b["setpoint_stale"].any()


def test_a_garbled_window_is_logged_counted_and_survived(graph):
    ctx, exe, add = graph
    logs: list = []
    probe = add(Node("log_probe", context=ctx))
    probe.create_subscription(Log, "/rosout", logs.append, 1000)
    states, _sps = open_loop_samples(40)
    traj = ButterflyTrajectory(load_trajectory_params())
    ctl = add(_controller(ctx, setpoint_stream=False))
    ctl._on_window(_window(traj, range(0, 10)))
    for k in range(5):
        ctl._on_state(states[k])
    bad = _window(traj, range(39, 0, -1))   # reversed, reaching back to answered steps 1..4
    bad.pose[3 * (39 - 30) + 1] = float("nan")                         # grid 30: NaN
    ctl._on_window(bad)
    short = _window(traj, range(40, 45))
    short.velocity = array("d", [0.0] * 4)                           # malformed: refused whole
    ctl._on_window(short)
    for k in range(5, 40):
        ctl._on_state(states[k])
    assert ctl.samples == 40
    assert (ctl.rejected_windows, ctl.out_of_order_windows) == (1, 1)
    assert ctl.stale_setpoints == 4 and ctl.duplicate_setpoints == 5  # grid 1..4; 5..9 held
    assert ctl.rejected_setpoints == 1
    h = ctl.history()
    assert list(np.flatnonzero(h["setpoint_held"])) == [30]
    assert not h["setpoint_stale"][:30].any() and np.all(np.isfinite(h["torque"]))
    expect = np.array([traj.setpoint(k * 1e-3).pose for k in range(40)])
    assert np.array_equal(np.delete(h["desired_pose"], 30, 0), np.delete(expect, 30, 0))
    assert np.array_equal(h["desired_pose"][30], expect[29])  # the last good one held
    for text in ("refused a setpoint window: malformed setpoint window",
                 "stamps not above the one before", "came after the sample",
                 "rejected setpoint for t = 0.030000 s: non-finite"):
        spin_until(exe, lambda text=text: any(text in m.msg for m in logs), 5.0)


def test_a_window_with_a_model_refused_setpoint_holds_the_last_good_one_at_its_use(graph):
    ctx, _exe, add = graph
    states, _sps = open_loop_samples(6)
    traj = ButterflyTrajectory(load_trajectory_params())
    ctl = add(_controller(ctx, setpoint_stream=False))
    w = _window(traj, range(6))
    w.pose[6:9] = array("d", [5.0, 5.0, 3.0])  # grid 2: unreachable
    ctl._on_window(w)
    assert ctl.rejected_setpoints == 0  # checked when its sample comes
    for st in states:
        ctl._on_state(st)
    assert ctl.rejected_setpoints == 1
    assert list(ctl.history()["setpoint_held"]) == [k == 2 for k in range(6)]


# ----------------------------------------------------------------------------- the whole cell
def test_a_lockstep_cell_on_windows_gives_the_streams_trace_bit_for_bit():
    sc = make_scenario(mode="flrac_afc", disturbance=dict(HARMONIC), duration=0.3,
                       name="test_windows")
    stream = run_cell(sc)
    windows = run_cell(sc, trajectory_parameters={"stream": False, "window_rate_hz": 10.0,
                                                  "window_length": 0.3},
                       controller_parameters={"setpoint_stream": False},
                       simulator_parameters={"clock_decimation": 20})
    both = run_cell(sc, trajectory_parameters={"window_rate_hz": 10.0})
    assert stream.steps == windows.steps == both.steps == 300
    for f in ("actual_pose", "torque", "desired_pose", "disturbance_estimate", "pose_error"):
        a = getattr(stream.trace, f).tobytes()
        assert a == getattr(windows.trace, f).tobytes() == getattr(both.trace, f).tobytes(), f
    assert windows.controller["stale_samples"] == both.controller["stale_samples"] == 0
