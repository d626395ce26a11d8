"""The ``trajectory`` node: publishes the butterfly (Eq. 33-34) ahead of need, in sim time.

Topic names are relative (``setpoint``, ``setpoint/window``, ``clock``): ``/setpoint`` ... without
a namespace, ``/cell2/setpoint`` ... with ``--ros-args -r __ns:=/cell2``.

Setpoints lie on the grid t_j = j * period (period = the controller's control period, read-only).
Two outputs carry them (rrr3_control.setpoint_window; each on or off, at least one on):

* the stream (``stream``, default on): one ``setpoint`` (CartesianSetpoint) per grid setpoint.
  At start the node publishes every t_j <= lookahead; on each ``/clock`` message at t_c every
  t_j <= t_c + lookahead not yet sent. The setpoint of an instant therefore reaches the
  controller before (or at worst together with) the sensor sample of that instant, and the
  setpoint stream never sits on the lockstep critical path. ``lookahead`` must cover the
  simulator's ``clock_decimation`` periods.
* windows (``window_rate_hz`` > 0, default off): one ``setpoint/window``
  (CartesianSetpointWindow) at start with every t_j <= window_length, then at the first /clock
  of each 1 / window_rate_hz of simulation time one with every t_j <= t_c + window_length not
  yet sent. Windows are consecutive and never overlap; together they hold the stream's setpoints
  bit for bit. The trajectory then needs /clock only at window_rate_hz, and a controller in
  another process gets a few messages a second instead of one per step. ``window_length`` must
  exceed the window period (refused otherwise) and also cover the simulator's clock_decimation
  periods and the wake_period.

The publishers are reliable and transient-local, so a
controller (or recorder) that joins late still receives the start window. The stream's history
keeps ``history_depth`` = max(``depth``, rrr3_common.qos.STREAM_DEPTH) setpoints (1000), the
windows' as many setpoints (``window_history`` windows): a separate
recorder starved of CPU is repaired from it (a keep-last 58 writer lost 599 setpoints of a
lockstep run under two CPU hogs, docs/recording.md). Before the run starts the history holds
only the start window (nothing else was published), so a late joiner at start gets exactly it; one
joining mid-run gets up to ``history_depth`` past setpoints, which the controller drops with its
first answer (they are older than its sample) and a recorder records as published.

A /clock that advances by more than the window (``depth`` grid periods) is told apart by how far:
up to ``max_catch_up`` [s of simulation] it is a burst (a CPU-starved node takes several /clock
ticks at once, or its keep-last reader dropped some): every setpoint in between is published, as
the controller needs each of them (``caught_up`` counts such bursts). Beyond ``max_catch_up`` it is
a jump (a garbage stamp, a system-time clock): the node skips forward to the window of the new
time, counts the jump (``clock_jumps``, ``skipped``) and logs a throttled warning, so one /clock
message costs at most max(``depth``, max_catch_up / period) setpoints. Windows follow the same
rules (``GridSchedule``), with window_length for lookahead; the counters (``published``,
``caught_up``, ``clock_jumps``, ``skipped``) are the stream's, or without it the windows'.

Parameters: the robot's (``robot.*``), the ButterflyParams fields (trajectory.yaml), ``period``
(default: controller.yaml's control_period) and the node's own (config/trajectory_node.yaml).

For viewers (rrr3_control.standard_outputs.TrajectoryOutputs): ``setpoint/pose`` (PoseStamped of
the desired pose at the /clock time, ``marker_rate``) and the whole desired path on
``robot_markers`` (at the first /clock, then every 1 / ``path_marker_rate``).

Real time across processes (``own_loop``, set by rrr3_bringup.graph_parameters): the executable
waits for /clock on a wait set of its own and wakes at most every ``wake_period`` (the queued
ticks are taken together), so at 1 kHz it wakes at most 200 times a second; the lookahead keeps
the setpoints ahead in between (``wake_period`` < lookahead / 2 and < window_length / 2, refused
otherwise).

Like the controller, the executable refuses to start (exit 2) when another node of its fully
qualified name is on the graph within ``name_check_wait`` and later warns when one appears
(``rrr3_common.unique_name``): two trajectories would both publish every setpoint. It subscribes
to /clock only once that check has passed and it spins (``open_clock``: the simulator waits for
the trajectory on /clock). With ``exit_on_done`` (default true) the executable ends, as after
SIGINT, once the run is over: the simulator's /clock writer had matched and is gone
(``run_over``); false keeps it up for the next run.

Before it publishes anything the node checks the whole path (``ButterflyTrajectory.check_path``:
reachable, both singularity margins >= ``check_margin``) and refuses to start with a clear error.
"""

from __future__ import annotations

import time
from array import array
from collections.abc import Mapping
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from visualization_msgs.msg import MarkerArray

from rrr3_common.entry_point import run_node
from rrr3_common.own_loop import OwnLoop
from rrr3_common.params import (
    ROBOT_SPECS,
    NodeParameters,
    ParamSpec,
    load_node_settings,
    load_specs,
)
from rrr3_common.peer_departure import PeerDeparture
from rrr3_common.qos import (
    EXIT_ACK_TIMEOUT_S,
    GRAPH_QOS,
    STREAM_DEPTH,
    setpoint_qos,
    wait_for_acks_on_exit,
)
from rrr3_common.stamps import decimation, msg_stamp_ns, set_stamp, stamp_ns
from rrr3_common.unique_name import SameNameMonitor, leave_graph_on_failure, wait_for_unique_name
from rrr3_model.errors import ModelError
from rrr3_model.model import Rrr3Model
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_msgs.msg import CartesianSetpoint, CartesianSetpointWindow

from .controllers import load_controller_config
from .conversions import fill_setpoint_msg
from .errors import ControlError, TrajectoryError
from .setpoint_window import GridSchedule, planned_motion
from .standard_outputs import TrajectoryOutputs
from .trajectory import (
    ButterflyParams,
    ButterflyTrajectory,
    load_trajectory_params,
    trajectory_schema,
)

__all__ = ["TrajectoryNode", "TRAJECTORY_SPECS", "main"]

#: spin_once without own_loop: the executor's turn [s wall] (run_node's granularity).
SPIN_TIMEOUT_S = 0.5

#: Descriptors of the ButterflyParams fields (rrr3_control/config/trajectory.yaml) and of the
#: setpoint grid period (rrr3_control/config/setpoint_grid.yaml).
TRAJECTORY_SPECS: Mapping[str, ParamSpec] = {**trajectory_schema().specs,
                                             **load_specs("rrr3_control", "setpoint_grid").specs}


class TrajectoryNode(Node):
    """The trajectory node (see the module docstring). Raises TrajectoryError (after logging it)
    when the path fails its check. Keyword arguments go to ``rclpy.node.Node``."""

    @leave_graph_on_failure
    def __init__(self, node_name: str = "trajectory", *, defer_clock: bool = False,
                 **kwargs: Any):
        super().__init__(node_name, **kwargs)
        robot0 = load_robot_params()
        params = NodeParameters(self)
        params.declare_dataclass("robot", robot0, ROBOT_SPECS, prefix="robot.")
        params.declare_dataclass("trajectory", load_trajectory_params(robot_params=robot0),
                                 TRAJECTORY_SPECS)
        params.declare("grid", {"period": load_controller_config().control_period},
                       TRAJECTORY_SPECS)
        params.declare_schema("own", load_node_settings("rrr3_control", "trajectory_node"))
        params.start()

        self.robot = RobotParams(**params.read("robot"))
        self.params = ButterflyParams(**params.read("trajectory"))
        own = {**params.read("grid"), **params.read("own")}
        self.period = float(own["period"])
        self.lookahead = float(own["lookahead"])
        self.own_loop = bool(own["own_loop"])
        self.wake_period = float(own["wake_period"])
        #: the executable: end once the simulator's /clock is gone (``run_over``)
        self.exit_on_done = bool(own["exit_on_done"])
        self._simulator = PeerDeparture(on_gone=lambda: self.get_logger().info(
            f"the run is over (no writer of {self._sub.topic_name} left): exiting "
            "(exit_on_done)"))
        self.stream = bool(own["stream"])
        self.window_rate_hz = float(own["window_rate_hz"])
        self.window_length = float(own["window_length"])
        #: grid periods between two windows (0: no windows)
        self.window_every = decimation(self.window_rate_hz, self.period)
        self._check_outputs()
        #: start-up wait of the executable for a same-name node (main: run_node before_ready)
        self.name_check_wait = float(own["name_check_wait"])
        period = float(own["name_check_period"])
        self.trajectory = ButterflyTrajectory(self.params)
        try:
            self.path_check = self.trajectory.check_path(Rrr3Model(self.robot))
        except (TrajectoryError, ModelError) as exc:
            self.get_logger().error(f"refusing to start: {exc}")
            raise TrajectoryError(f"trajectory node refuses to start: {exc}") from exc
        self.get_logger().info(
            f"butterfly on home pose {list(self.params.home_pose)}: path checked, smallest "
            "singularity "
            f"margin {self.path_check.min_margin:.3f} at t = {self.path_check.t_min:.3f} s")

        max_catch_up = float(own["max_catch_up"])
        #: which grid setpoints each output sends for a /clock time (rrr3_control.setpoint_window)
        self._stream = (GridSchedule(self.period, self.lookahead, max_catch_up)
                        if self.stream else None)
        self._window = (GridSchedule(self.period, self.window_length, max_catch_up)
                        if self.window_every else None)
        primary = self._stream or self._window
        assert primary is not None  # _check_outputs: one of them is on
        self._primary = primary
        #: the window: setpoints one /clock tick publishes at most in a steady run
        self.depth = primary.depth
        #: a /clock advance publishing more than this many setpoints is a jump (module docstring)
        self.max_catch_up = primary.max_catch_up
        #: the writer's history (late joiners, repairs of a starved reader)
        self.history_depth = max(self.depth, STREAM_DEPTH)
        # relative names: `--ros-args -r __ns:=/cell2` moves the whole cell
        self._pub = (self.create_publisher(CartesianSetpoint, "setpoint",
                                           setpoint_qos(self.history_depth))
                     if self.stream else None)
        #: windows kept for late joiners and repairs: as many setpoints as the stream's history
        self.window_history = (max(2, -(-self.history_depth // self.window_every) + 1)
                               if self.window_every else 0)
        self._pub_window = (self.create_publisher(CartesianSetpointWindow, "setpoint/window",
                                                  setpoint_qos(self.window_history))
                            if self.window_every else None)
        self.windows_published = 0
        self._window_slot = 0  # the start window is slot 0; then one per window_every periods
        #: the /clock subscription and the own loop (``open_clock``)
        self._sub: Any = None
        self._own_loop: Any = None
        self._next_wake = 0.0
        self._msg = CartesianSetpoint()
        self.name_monitor = (SameNameMonitor(self, period, Clock(clock_type=ClockType.STEADY_TIME))
                             if period > 0 else None)
        #: /clock messages taken
        self.clock_received = 0
        self._views = TrajectoryOutputs(self.trajectory)
        self._pose_every = decimation(own["marker_rate"], self.period)   # grid periods; 0 = off
        self._path_every = decimation(own["path_marker_rate"], self.period)
        self._pub_pose = self.create_publisher(PoseStamped, "setpoint/pose", GRAPH_QOS)
        self._pub_path = self.create_publisher(MarkerArray, "robot_markers", GRAPH_QOS)
        self._pose_slot = -1  # last j // _pose_every published (j: the /clock's grid index)
        self._path_slot = -1  # the path goes out at the first /clock, then once per _path_every
        self._publish_until(0.0)
        self._publish_window(0.0, 0)
        if not defer_clock:
            self.open_clock()

    def open_clock(self) -> None:
        """Subscribe ``clock`` (once). The simulator starts when the trajectory is on /clock
        (``required_clock_subscribers``): the executable (``defer_clock``) subscribes only at its
        first spin, after its start-up name check (``name_check_wait``, 3 s), so that the run does
        not start while nothing extends the setpoint window."""
        if self._sub is not None:
            return
        self._sub = self.create_subscription(ClockMsg, "clock", self._on_clock, 10)
        self._own_loop = OwnLoop(self, [(self._sub, self._on_clock, False)])

    def run_over(self) -> bool:
        """``exit_on_done``: true once a simulator's /clock writer had matched and none is left
        (the run ended: done, stopped, or the simulator killed and its DDS lease expired); looks
        at most every PeerDeparture.PERIOD_S. False without ``exit_on_done``."""
        if not self.exit_on_done or self._sub is None:
            return False
        return self._simulator.check(time.monotonic(), self._sub.get_publisher_count)

    # ---- counters of the stream (or, without it, of the windows) -------------------------------
    @property
    def published(self) -> int:
        """Setpoints published on the stream (without it: in windows)."""
        return self._primary.published

    @property
    def caught_up(self) -> int:
        """/clock advances beyond the window published whole (bursts)."""
        return self._primary.caught_up

    @property
    def clock_jumps(self) -> int:
        return self._primary.clock_jumps

    @property
    def skipped(self) -> int:
        """Setpoints skipped by clock jumps."""
        return self._primary.skipped

    @property
    def window_setpoints(self) -> int:
        """Setpoints published in windows."""
        return self._window.published if self._window is not None else 0

    def _check_outputs(self) -> None:
        """Refuse (TrajectoryError, logged) a set-up that publishes nothing or whose windows
        come too late for the buffer ahead."""
        problems = []
        if not self.stream and not self.window_every:
            problems.append("stream is false and window_rate_hz is 0: nothing would be published")
        if self.window_every and self.window_length <= self.window_every * self.period:
            problems.append(
                f"window_length = {self.window_length} s must exceed the window period "
                f"1 / window_rate_hz = {self.window_every * self.period} s (the controller's "
                "buffer would run dry before the next window)")
        horizons = ([("lookahead", self.lookahead)] if self.stream else []) + (
            [("window_length", self.window_length)] if self.window_every else [])
        for name, horizon in horizons:
            if self.own_loop and self.wake_period >= 0.5 * horizon:
                problems.append(f"wake_period = {self.wake_period} s must stay below {name} / 2 "
                                f"= {0.5 * horizon} s with own_loop (the setpoints would fall "
                                "behind)")
        if problems:
            msg = "; ".join(problems)
            self.get_logger().error(f"refusing to start: {msg}")
            raise TrajectoryError(f"trajectory node refuses to start: {msg}")

    def _log_jump(self, t: float, skipped: int, first: int, jumps: int) -> None:
        self.get_logger().warning(
            f"/clock jumped to t = {t:.6f} s ({skipped} setpoints ahead of "
            "the stream): "
            f"skipping them, publishing only the window from t = {first * self.period:.6f} s "
            f"({jumps} jumps so far)", throttle_duration_sec=1.0)

    def _publish_until(self, t: float) -> None:
        """The stream (``stream``): publish every grid setpoint with t_j <= t + lookahead not yet
        sent: beyond the window ``depth`` a burst up to ``max_catch_up`` setpoints (all
        published, counted in ``caught_up``), beyond that a jump (only the window of the new
        time; counted, logged)."""
        if self._stream is None or self._pub is None:
            return
        adv = self._stream.advance(t)
        if adv.skipped:
            self._log_jump(t, adv.skipped, adv.first, self._stream.clock_jumps)
        for j in range(adv.first, adv.last + 1):
            tj = j * self.period
            fill_setpoint_msg(self._msg, self.trajectory.setpoint(tj), stamp_ns(tj))
            self._pub.publish(self._msg)

    def _publish_window(self, t: float, ns: int) -> None:
        """Windows (``window_rate_hz``): one CartesianSetpointWindow of every grid setpoint with
        t_j <= t + window_length not yet sent (the same burst and jump rules), stamped ``ns``
        (the /clock time); nothing when none is new."""
        if self._window is None or self._pub_window is None:
            return
        adv = self._window.advance(t)
        if adv.skipped and self._stream is None:
            self._log_jump(t, adv.skipped, adv.first, self._window.clock_jumps)
        if adv.size == 0:
            return
        times, pose, vel, acc = planned_motion(self.trajectory, adv.first, adv.last,
                                               self.period)
        m = CartesianSetpointWindow()
        set_stamp(m.header.stamp, ns)
        m.stamp_ns = array("q", [stamp_ns(tj) for tj in times])
        m.pose = array("d", pose.tobytes())
        m.velocity = array("d", vel.tobytes())
        m.acceleration = array("d", acc.tobytes())
        self._pub_window.publish(m)
        self.windows_published += 1

    def _on_clock(self, msg: ClockMsg) -> None:
        self.clock_received += 1
        ns = msg_stamp_ns(msg.clock)
        self._publish_until(ns * 1e-9)
        j = int(round(ns * 1e-9 / self.period))  # the clock's grid index
        if self.window_every and j // self.window_every > self._window_slot:  # once per slot
            self._window_slot = j // self.window_every
            self._publish_window(ns * 1e-9, ns)
        if self._pose_every and j // self._pose_every > self._pose_slot:  # once per slot
            self._pose_slot = j // self._pose_every
            self._pub_pose.publish(self._views.fill_pose(j * self.period, ns))
        if self._path_every and j // self._path_every > self._path_slot:
            self._path_slot = j // self._path_every
            self._pub_path.publish(self._views.fill_path(ns))

    def spin_once(self, executor) -> None:
        """One turn of the executable's spin loop (run_node's ``spin_once``). Without
        ``own_loop``: ``executor.spin_once``. With it (rrr3_common.own_loop): sleep until
        ``wake_period`` after the last wake, wait up to the executor's next turn on a wait set
        holding only the /clock subscription, take every queued /clock (``_on_clock`` each, in
        order) and give the executor a non-blocking turn every SERVICE_PERIOD_S (parameter
        services, the same-name check). At 1 kHz and a 5 ms wake_period the node wakes 200
        times a second instead of 1000, publishing every setpoint all the same."""
        self.open_clock()
        if not self.own_loop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        loop = self._own_loop
        loop.serve(executor)
        now = time.monotonic()
        rest = min(self._next_wake, loop.next_service) - now
        if rest > 0.0:
            time.sleep(rest)
        loop.wait(loop.next_service - time.monotonic())
        if loop.take():
            self._next_wake = time.monotonic() + self.wake_period


def _on_exit(node: TrajectoryNode, _reason: str) -> None:
    """run_node's on_exit: wait (bounded) until every reader acknowledged the last setpoints, so
    that a separate recorder starved of CPU gets them repaired before this writer goes (measured:
    without it a realtime recording under SCHED_FIFO lost the last 66 of 551 setpoints)."""
    streamed = node._stream.published if node._stream is not None else 0
    node.get_logger().info(
        f"received {node.clock_received} /clock; published {streamed} setpoints on the stream, "
        f"{node.windows_published} windows ({node.window_setpoints} setpoints)")
    wait_for_acks_on_exit(node, tuple(p for p in (node._pub, node._pub_window) if p is not None),
                          EXIT_ACK_TIMEOUT_S)


def main(args: list | None = None) -> int:
    """``ros2 run rrr3_control trajectory [--ros-args ...]``: spins until SIGINT/SIGTERM or, with
    ``exit_on_done`` (default), until the run is over (``run_over``: the simulator's /clock
    gone), exit 0 either way; a refused start (bad parameter, path check, another node of its
    fully qualified name on the graph within ``name_check_wait``) exits 2
    (rrr3_common.entry_point.run_node). /clock is subscribed at the first spin, after the name
    check (``open_clock``)."""
    return run_node(lambda: TrajectoryNode(defer_clock=True), "trajectory", args,
                    startup_errors=(ControlError, ModelError),
                    runtime_errors=(ControlError, ModelError),
                    before_ready=lambda node, stop: wait_for_unique_name(
                        node, node.name_check_wait, stop=stop), on_exit=_on_exit,
                    spin_once=lambda node, executor: node.spin_once(executor),
                    finished=lambda node: node.run_over())


if __name__ == "__main__":
    raise SystemExit(main())
