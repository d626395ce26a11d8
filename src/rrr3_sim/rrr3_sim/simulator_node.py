"""The ``simulator`` node: a thin ROS 2 shell around ``rrr3_sim.plant.Plant``.

Publishes (stamped with simulation time t_k = k dt; relative names, so ``-r __ns:=/cell2`` moves
them all; without a namespace ``/clock`` ...): ``clock``, ``actuators/state``
(rrr3_msgs/ActuatorState, step k, this run's ``session``), ``platform/state`` (ground truth),
``disturbance`` (applied), ``joint_states`` (9 joints: positions, velocities, efforts;
decimated), ``simulator/status`` (decimated, and on every event); standard types for viewers
(rrr3_sim.standard_outputs, rates in simulation time): ``robot_markers`` and ``platform/pose``
(``marker_rate``), ``diagnostics`` (``diagnostics_rate``, and when the run ends);
``robot_description`` (std_msgs/String, the URDF of rrr3_model.urdf, transient local, once at
start; ``publish_robot_description``); with ``record_batch_steps`` > 0 ``simulator/batch``
(rrr3_msgs/SimulatorBatch: the data topics' messages and the commands received over that many
steps, for a recorder in another process; the data topics but ``actuators/state`` then go out live
at every ``batch_live_decimation``-th message: docs/recording.md, "Batches"). With
``foxglove_port`` > 0 the live view
(rrr3_sim.live_view: a Foxglove WebSocket server of its own threads) gets the sensors of every
step, samples them at ``foxglove_rate_hz``, the diagnostics and the trajectory's viewer pose
(``setpoint/pose``, subscribed only then). Subscribes, by
``command_interface``, ``actuators/command`` (rrr3_msgs/TorqueCommand; ``step`` and ``session``
echo the sample it answers; the default), ``forward_command_topic`` (std_msgs/Float64MultiArray
as a forward_command_controller publishes it: answers the step awaiting a command) or
``joint_command_topic`` (sensor_msgs/JointState efforts by joint name as topic_based_ros2_control
publishes them: answers the step of its header stamp); ``command_interfaces`` translates them.

Start (both timings): once ``actuators/state`` has a subscriber (and ``clock`` with
``start_after_clock_subscriber``), every node of ``required_subscribers`` subscribes to every
topic above and every node of ``required_clock_subscribers`` to ``clock`` (each matched by DDS,
not only in the graph); waiting is logged naming who is missing, bounded by
``start_wait_timeout`` (0: ``command_timeout``).

Timing (parameter ``timing``, read-only):

* ``lockstep`` (default): step k -> k+1 runs inside the command callback, only when the command
  with ``step == k`` arrived (event-driven). A slow steady-clock timer (``resend_period``)
  starts the run, re-sends the current sample if no answer came (startup races), and stops the
  node with a clear error after ``command_timeout`` wall seconds without an answer.
* ``realtime``: sample 0 is held (no step, ``clock`` at 0, re-sent every ``resend_period``)
  until the controller answers it; from that moment t0 the step k -> k+1 is due at
  t0 + (k + 1) dt (``step_schedule.StepSchedule``: lateness, deadline misses beyond
  ``deadline_tolerance``). The executable steps from its own loop (``spin_once``); under another
  executor a steady dt timer does. The latest command is held; steps without the answer to their
  own sample are missed commands; after ``watchdog_timeout`` wall seconds of silence the torque
  is zero (``watchdog_tripped``, ``watchdog_trips``).

Control rate (``control_rate_hz``, 0 = the plant rate): a sample on ``actuators/state`` and a
command only every plant rate / control rate plant steps, the plant stepping at its own dt under
a zero-order hold of the command (``control_rate.ControlRate``); realtime schedules, watches and
counts per control period, its plant steps run together at the period's due time.

Commands with another session are refused (``refused_commands``), for a past step counted stale
(``stale_commands``), for a future step rejected; bad commands (NaN, inf, wrong length) are
rejected with zero torque for that step; each kind is logged (one line a second, with the running
count) and the run goes on. Other publishers on the command topic are named from the graph
(``intruders``). Torques beyond the limit are clipped by the plant and reported. With
``duration`` > 0 [s of simulation] the node reports done (``done``; status message 'done'). On
exit (done, stopped, SIGINT/SIGTERM) the run's summary goes to ``summary_path`` (JSON).

Parameters: the robot's (``robot.*``, robot.yaml), the plant's (PlantConfig fields, plant.yaml),
the disturbance (``disturbance.*``: plant.yaml's, the harmonic keys' defaults the paper's from
disturbances.yaml), the joint sensor models (``sensors.*``, sensors.yaml: defaults exact) and
the node's own (config/simulator_node.yaml: timing, duration, timeouts, decimations,
required_subscribers, summary_path...); every one declared with a descriptor, validated and
read through ``rrr3_common.params.NodeParameters`` (every node's one settings path), an unknown
override refused.

The node translates messages, parameters and timers into calls on pure cores beside
``plant.py`` (no ROS, tested without rclpy): ``command_arbiter`` (each command's session and
step, the torque check), ``run_state`` (the run's course, what the steady timer does),
``start_gate`` (who must be there before the first step), ``realtime_hold`` and ``watchdog``
(the torque of a realtime step), ``step_schedule`` (due times, lateness), ``intruder_verdict``
(the paired controller, the intruders), ``counters``, ``log_throttle``, ``step_history``,
``run_report``, ``control_rate`` (the samples), ``verdict_warnings`` (the lines of the commands'
verdicts and of the watchdog) and ``live_view_opening``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from rrr3_common.entry_point import run_node
from rrr3_common.own_loop import OwnLoop, profile_of
from rrr3_common.params import (
    ROBOT_SPECS,
    NodeParameters,
    ParamSpec,
    load_node_settings,
    load_specs,
)
from rrr3_common.qos import (
    BATCH_QOS,
    DESCRIPTION_QOS,
    EXIT_ACK_TIMEOUT_S,
    GRAPH_QOS,
    STREAM_QOS,
    wait_for_acks_on_exit,
)
from rrr3_common.stamps import decimation, msg_stamp_ns, set_stamp, stamp_ns
from rrr3_common.step_batch import StepBatch
from rrr3_common.visualization import path_marker
from rrr3_model.errors import ModelError
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_model.urdf import JOINT_NAMES as URDF_JOINT_NAMES
from rrr3_msgs.msg import (
    ActuatorState,
    Disturbance,
    PlatformState,
    SimulatorBatch,
    SimulatorStatus,
    TorqueCommand,
)

from .command_arbiter import CommandArbiter, Verdict, draw_session
from .command_interfaces import (
    FLOAT64_MULTI_ARRAY,
    JOINT_STATE,
    Command,
    CommandTranslator,
)
from .command_publishers import CommandPublishers
from .control_rate import ControlRate
from .counters import CommandCounters
from .disturbance import disturbance_parameters, flat_disturbance_config
from .errors import PlantConfigError, SimError
from .intruder_verdict import UNNAMED_CHECKS, IntruderVerdict
from .live_view_opening import desired_pose, open_live_view, opened_line
from .log_throttle import LogThrottle
from .plant import Plant, PlantConfig, load_plant_config, plant_schema, warm_up
from .realtime_hold import RealtimeHold
from .run_report import RunReport, save_summary
from .run_state import TIMING_MODES, RunState, Tick
from .sensor_models import SensorConfig, SensorModel, load_sensor_config, sensor_schema
from .standard_outputs import SimulatorOutputs, robot_description
from .start_gate import StartGate, Subscriber, node_names, subscriber_matches
from .step_history import StepHistory
from .step_schedule import StepSchedule
from .verdict_warnings import VerdictWarnings
from .watchdog import Change, Watchdog

if TYPE_CHECKING:
    from .live_view import LiveView

__all__ = ["SimulatorNode", "TIMING_MODES", "JOINT_NAMES", "disturbance_parameters",
           "subscriber_matches", "draw_session", "MAX_CATCH_UP", "UNNAMED_CHECKS", "main"]

_TRANSIENT_LOCAL = DurabilityPolicy.TRANSIENT_LOCAL  # a subscriber our volatile writers never match

#: Names of the nine joints of /joint_states (order of rrr3_model.kinematics.joint_angles), the
#: joints of the robot description (rrr3_model.urdf).
JOINT_NAMES = URDF_JOINT_NAMES

#: Descriptors of the PlantConfig fields (rrr3_sim/config/plant.yaml; the disturbance mapping is
#: declared flat, disturbance.*: rrr3_sim/config/disturbance_parameters.yaml).
_PLANT_SPECS: Mapping[str, ParamSpec] = plant_schema().specs
_DIST_SPECS: Mapping[str, ParamSpec] = load_specs("rrr3_sim", "disturbance_parameters").specs

#: Realtime: at most this many overdue steps are run back to back in one timer call.
MAX_CATCH_UP = 10
#: SimulatorBatch's sequences (its .msg): the columns of numbers and the arrays of messages
_BATCH_SEQUENCES = tuple(name for name, t in SimulatorBatch.get_fields_and_field_types().items()
                         if t.startswith("sequence<"))
#: of those, the arrays of messages (not kept alive from one batch to the next)
_BATCH_MESSAGES = tuple(name for name, t in SimulatorBatch.get_fields_and_field_types().items()
                        if t.startswith("sequence<") and "/" in t)
#: spin_once: the executor's turn when it waits for anything [s wall] (run_node's granularity).
SPIN_TIMEOUT_S = 0.5


def _of(core: str, name: str, doc: str) -> property:
    """A read-only attribute of the node that is the attribute ``name`` of its core ``core``."""
    return property(lambda self: getattr(getattr(self, core), name), doc=doc)


def _parameters(node: Node) -> tuple[RobotParams, PlantConfig, dict[str, Any], SensorConfig]:
    """The simulator's parameters (the module docstring's), declared with their descriptors,
    validated and read through ``NodeParameters``: (robot, plant config, the node's own
    settings, sensor config)."""
    params = NodeParameters(node)
    params.declare_dataclass("robot", load_robot_params(), ROBOT_SPECS, prefix="robot.")
    robot = RobotParams(**params.read("robot"))  # before the plant's: its home pose
    plant0 = load_plant_config()
    if not plant0.initial_pose:  # [] in plant.yaml: this robot's home pose
        plant0 = dataclasses.replace(plant0, initial_pose=robot.home_pose)
    # every PlantConfig field but the disturbance mapping, declared flat (disturbance.*); a new
    # field without a ParamSpec fails here loudly
    params.declare_dataclass("plant", plant0, _PLANT_SPECS, skip=("disturbance",))
    params.declare("disturbance", disturbance_parameters(plant0.disturbance), _DIST_SPECS,
                   prefix="disturbance.")
    params.declare_schema("sensors", sensor_schema(), prefix="sensors.")
    params.declare_schema("own", load_node_settings("rrr3_sim", "simulator_node"))
    params.start()
    dist = flat_disturbance_config(params.read("disturbance"))
    return (robot, PlantConfig(**params.read("plant"), disturbance=dist), params.read("own"),
            load_sensor_config(**params.read("sensors")))


def _on_desired(live: LiveView) -> Callable[[PoseStamped], None]:
    """The ``setpoint/pose`` callback of the live view ``live`` (live_view_opening.desired_pose)."""
    def on_desired(m: PoseStamped) -> None:
        p = m.pose
        desired_pose(live, msg_stamp_ns(m.header.stamp), p.position, p.orientation)
    return on_desired


class _Graph:
    """The node's graph as ``start_gate.StartGate`` reads it (writers: rclpy publishers)."""

    def __init__(self, node: Node):
        self._node = node

    def topic(self, w: Any) -> str:
        return w.topic_name

    def matched(self, w: Any) -> int:
        return w.get_subscription_count()

    def subscribers(self, w: Any) -> list[Subscriber]:
        return [Subscriber(i.node_namespace, i.node_name,
                           i.qos_profile.durability != _TRANSIENT_LOCAL)
                for i in self._node.get_subscriptions_info_by_topic(w.topic_name)]


class _Writers:
    """The simulator's publishers and reused messages: fill and publish, each topic with its
    decimation. Relative names (docs/nodes.md): '-r __ns:=/cell2' moves them all; no
    namespace: /clock... The data writers keep STREAM_DEPTH samples (a separate recorder starved
    of CPU is repaired from them: rrr3_common.qos); the viewers' writers are GRAPH_QOS.

    node: the SimulatorNode; report: its ``RunReport`` (status and diagnostics values); views:
    its ``SimulatorOutputs`` (the standard messages); settings: the node's (decimations, rates,
    record_batch_steps); live: the live view (``rrr3_sim.live_view.LiveView``) or None.

    With ``record_batch_steps`` > 0 every message of the data topics also goes into a
    ``StepBatch`` (with the commands received, ``command``), published as one
    rrr3_msgs/SimulatorBatch on ``simulator/batch`` every that many steps (``flush``: also at
    the run's end); the data topics but ``actuators/state`` then carry every
    ``batch_live_decimation``-th of their messages (events' statuses and the end's /clock
    always). Without it every call publishes as before and nothing else is made.
    """

    def __init__(self, node: Node, report: RunReport, views: SimulatorOutputs,
                 settings: Mapping[str, Any], dt: float, timing: str, disturbance: str,
                 live: LiveView | None = None):
        pub = node.create_publisher
        self.clock = pub(ClockMsg, "clock", STREAM_QOS)
        self.state = pub(ActuatorState, "actuators/state", STREAM_QOS)
        self.platform = pub(PlatformState, "platform/state", STREAM_QOS)
        self.dist = pub(Disturbance, "disturbance", STREAM_QOS)
        self.joints = pub(JointState, "joint_states", STREAM_QOS)
        self.status = pub(SimulatorStatus, "simulator/status", STREAM_QOS)
        self.markers = pub(MarkerArray, "robot_markers", GRAPH_QOS)
        self.pose = pub(PoseStamped, "platform/pose", GRAPH_QOS)
        self.diag = pub(DiagnosticArray, "diagnostics", GRAPH_QOS)
        # the data topics (required_subscribers subscribe to each); not the viewers' topics
        # (robot_markers, platform/pose, diagnostics): a late recorder may miss their first
        # messages, never a data topic's
        self.data: tuple[Any, ...] = (self.clock, self.state, self.platform, self.dist,
                                      self.joints, self.status)
        self._report, self._views, self._dt = report, views, dt
        self._dec = {k: int(settings[k + "_decimation"]) for k in
                     ("clock", "platform", "disturbance", "joint_state", "status")}
        self._dec_markers = decimation(settings["marker_rate"], dt)  # 0 = off
        self.dec_diag = decimation(settings["diagnostics_rate"], dt)
        self._m_clock, self._m_state = ClockMsg(), ActuatorState()
        self._m_platform, self._m_dist, self._m_status = (PlatformState(), Disturbance(),
                                                          SimulatorStatus())
        self._m_dist.model = disturbance
        self._m_status.timing = timing
        self._m_state.session = self._m_status.session = report.session
        self._state_first = timing == "realtime"
        self.live = live
        steps = int(settings["record_batch_steps"])
        #: the batch being filled (record_batch_steps > 0), else None
        self.batching = (StepBatch(steps, int(settings["batch_live_decimation"])) if steps
                         else None)
        self.batch = None
        self._m_batch = SimulatorBatch(session=report.session, disturbance_model=disturbance)
        if self.batching is not None:
            self.batch = pub(SimulatorBatch, "simulator/batch", BATCH_QOS)
            self.data = (*self.data, self.batch)
        #: topic key -> live period [steps] (batching: every batch_live_decimation-th message)
        self._every = {k: (self.batching.live_every(d) if self.batching is not None else 1)
                       for k, d in self._dec.items()}
        self._session, self._timing = report.session, timing

    def _status_message(self) -> SimulatorStatus:
        """The status to fill: the reused one, or with batching a batch slot (pooled) of the same
        constant fields."""
        b = self.batching
        if b is None:
            return self._m_status
        return b.slot("status", lambda: SimulatorStatus(timing=self._timing,
                                                         session=self._session))

    def _send(self, key: str, pub: Any, msg: Any, k: int, force_live: bool = False) -> None:
        """Publish ``msg`` of step ``k`` on ``pub``; with batching only when the live rule says
        so (or ``force_live``): the batch has it already (its columns, ``_keep_joints``)."""
        b = self.batching
        if b is None or force_live or b.live(k, self._every[key]):
            pub.publish(msg)

    def _keep_joints(self, msg: JointState, k: int) -> JointState:
        """With batching: a copy of the reused joint state ``msg`` into the batch (its arrays
        are shared: ``fill_joint_state`` replaces them, never changes them)."""
        if self.batching is not None:
            c = JointState(name=msg.name, position=msg.position, velocity=msg.velocity,
                           effort=msg.effort)
            c.header.frame_id = msg.header.frame_id
            c.header.stamp.sec, c.header.stamp.nanosec = (msg.header.stamp.sec,
                                                          msg.header.stamp.nanosec)
            self.batching.add("joint_states", c)
            self.batching.note_step(k)
        return msg

    def command(self, msg: TorqueCommand) -> None:
        """A TorqueCommand received (any verdict): into the batch (no copy: rclpy made it)."""
        if self.batching is not None:
            self.batching.add("commands", msg)

    def flush(self) -> None:
        """Publish the batch being filled as one SimulatorBatch (nothing when empty)."""
        b = self.batching
        if b is None or self.batch is None:
            return
        if not len(b):
            b.skip()
            return
        seq, first, last, items = b.take()
        m = self._m_batch
        m.sequence, m.first_step, m.last_step = seq, first, last
        for name in _BATCH_SEQUENCES:  # what this batch has none of: empty
            setattr(m, name, items.get(name, ()))
        self.batch.publish(m)
        for name in _BATCH_MESSAGES:
            setattr(m, name, [])  # not kept alive until the next batch

    def flush_if_due(self) -> None:
        """``flush`` once the batch spans record_batch_steps steps."""
        if self.batching is not None and self.batching.due():
            self.flush()

    def _stamp_ns(self, k: int) -> int:
        return stamp_ns(k * self._dt)  # t_k = k dt, every node's rounding (rrr3_common.stamps)

    def sample(self, s, to_controller: bool = True) -> None:
        """The essential per-step messages: /clock and (``to_controller``: a sample of the
        control rate) /actuators/state of sensors ``s`` (realtime: the state first, it is the
        controller's critical path; lockstep: as ever)."""
        if not to_controller:
            if s.step % self._dec["clock"] == 0:
                self.clock_at(s.step)
            return
        ns = self._stamp_ns(s.step)
        m = self._m_state
        set_stamp(m.header.stamp, ns)
        m.step = s.step
        m.position[:] = s.joint_position
        m.velocity[:] = s.joint_velocity
        m.acceleration[:] = s.joint_acceleration
        m.effort[:] = s.joint_effort
        if self._state_first:
            self.state.publish(m)
        if s.step % self._dec["clock"] == 0:
            self.clock_at(s.step)
        if not self._state_first:
            self.state.publish(m)
        b = self.batching
        if b is not None:  # the batch's columns (SimulatorBatch): one row a message
            b.note_step(s.step)
            b.put("state_ns", "q", (ns,), row=True)
            b.put("state_step", "Q", (s.step,))
            b.put("state_position", "d", s.joint_position)
            b.put("state_velocity", "d", s.joint_velocity)
            b.put("state_acceleration", "d", s.joint_acceleration)
            b.put("state_effort", "d", s.joint_effort)

    def clock_at(self, k: int, force_live: bool = False) -> None:
        """/clock at sample k (``force_live``: also with batching: the run's last)."""
        ns = self._stamp_ns(k)
        m = self._m_clock
        set_stamp(m.clock, ns)
        if self.batching is not None:
            self.batching.put("clock_ns", "q", (ns,), row=True)
        self._send("clock", self.clock, m, k, force_live)

    def truth(self, s, saturated: bool, force_status: bool = False, message: str = "") -> None:
        """Ground truth, joint states, viewers, diagnostics and status of sensors ``s`` (each
        with its decimation; ``force_status``: platform, disturbance and status anyway)."""
        ns = self._stamp_ns(s.step)
        k = s.step
        if k % self._dec["platform"] == 0 or force_status:
            m = self._m_platform
            set_stamp(m.header.stamp, ns)
            m.pose[:] = s.pose
            m.velocity[:] = s.pose_dot
            m.acceleration[:] = s.pose_ddot
            b = self.batching
            if b is not None:
                b.put("platform_ns", "q", (ns,), row=True)
                b.put("platform_pose", "d", s.pose)
                b.put("platform_velocity", "d", s.pose_dot)
                b.put("platform_acceleration", "d", s.pose_ddot)
            self._send("platform", self.platform, m, k)
        if k % self._dec["disturbance"] == 0 or force_status:
            m = self._m_dist
            set_stamp(m.header.stamp, ns)
            m.effort[:] = s.disturbance
            if self.batching is not None:
                self.batching.put("disturbance_ns", "q", (ns,), row=True)
                self.batching.put("disturbance_effort", "d", s.disturbance)
            self._send("disturbance", self.dist, m, k)
        if k % self._dec["joint_state"] == 0:
            self._send("joint_state", self.joints,
                       self._keep_joints(self._views.fill_joint_state(s, ns), k), k)
        if self._dec_markers and k % self._dec_markers == 0:
            self.markers.publish(self._views.fill_markers(s, ns))
            self.pose.publish(self._views.fill_pose(s, ns))
        if self.live is not None:
            self.live.step(s, ns)
        if self.dec_diag and k % self.dec_diag == 0:
            self.diagnostics(s)
        if k % self._dec["status"] == 0 or force_status:
            self.status_of(s, saturated, message)

    def status_of(self, s, saturated: bool, message: str = "") -> None:
        """/simulator/status at sensors ``s`` (``RunReport.status``)."""
        m = self._status_message()
        if self.batching is not None:
            self.batching.note_step(s.step)
        set_stamp(m.header.stamp, self._stamp_ns(s.step))
        for key, value in self._report.status(s.step, s.singularity_margins, saturated,
                                              message).items():
            setattr(m, key, value)
        self._send("status", self.status, m, s.step, force_live=bool(message))

    def diagnostics(self, s) -> None:
        """/diagnostics at sensors ``s`` (``RunReport.diagnostics``)."""
        values = self._report.diagnostics(s.singularity_margins)
        ns = self._stamp_ns(s.step)
        msg = self._views.fill_diagnostics(values, ns)
        self.diag.publish(msg)
        if self.live is not None:
            self.live.diagnostics(msg, ns)


class SimulatorNode(Node):
    """The simulator node (see the module docstring).

    Keyword arguments go to ``rclpy.node.Node`` (``context``, ``parameter_overrides``,
    ``cli_args``...). ``keep_history=True`` keeps per-step arrays in memory (``history()``) for the
    one-process cell and the tests; it publishes nothing more. Attributes ``done`` (bool) and
    ``error`` (str or None) tell how the run ended; ``live_view`` is the live view
    (``foxglove_port``) or None.
    """

    done = _of("_run", "done", "The run reached its duration.")
    error = _of("_run", "error", "Why the run stopped with an error, or None.")
    halted = _of("_run", "halted", "The reason of an end from outside (halt), or None.")
    started = _of("_run", "started", "Sample 0 was published (lockstep: the run is on).")
    clock_running = _of("_run", "clock_running", "Realtime: the schedule runs (step 0 answered).")
    stopped = _of("_run", "stopped", "True once the run ended (done, error or halted).")
    session = _of("_arbiter", "session", "This run's token (non-zero uint64).")
    rejected_commands = _of("counters", "rejected_commands", "Bad or future-step commands.")
    refused_commands = _of("counters", "refused_commands", "Commands of another session.")
    stale_commands = _of("counters", "stale_commands", "Commands for a step already passed.")
    missed_commands = _of("counters", "missed_commands", "Realtime steps without their answer.")
    resends = _of("counters", "resends", "Samples published again for want of an answer.")
    watchdog_tripped = _of("_watchdog", "tripped", "Realtime: zero torque for silence now.")
    watchdog_trips = _of("_watchdog", "trips", "Realtime: how often the watchdog tripped.")
    first_watchdog_trip_time = _of("_watchdog", "first_trip_time", "Sim time of trip 1 or None.")
    command_publishers = _of("_verdict", "command_publishers", "The command publishers' names.")
    intruders = _of("_verdict", "intruders", "Command publishers other than the paired one.")
    _paired = _of("_verdict", "paired", "The paired controller ('' several, None not yet).")
    deadline_misses = _of("schedule", "misses", "Realtime steps later than due + tolerance.")

    def __init__(self, node_name: str = "simulator", *, keep_history: bool = False, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self.robot, self.plant_config, self.settings, self.sensor_config = _parameters(self)
        # -- the plant and the run's cores (package errors are reported at the boundary: main) --
        st = self.settings
        self.plant = Plant(self.plant_config, self.robot,
                           sensor_model=SensorModel(self.sensor_config, self.plant_config.dt))
        self.plant.reset(self.plant_config.initial_pose, self.plant_config.initial_velocity)
        warm_up(self.plant_config, self.robot)
        self.dt = self.plant_config.dt
        #: the samples: every rate.every plant steps (control_rate_hz; ControlRateError if not
        #: a whole divisor of the plant rate)
        self.rate = ControlRate(self.dt, float(st["control_rate_hz"]))
        self.timing = st["timing"]
        if self.timing == "realtime":
            self.rate.check_watchdog(float(st["watchdog_timeout"]))
        dur = float(st["duration"])
        self.n_steps = int(round(dur / self.dt)) if dur > 0 else 0
        try:
            views = SimulatorOutputs(self.robot, JOINT_NAMES, int(st["marker_trail_length"]),
                                     int(st["marker_trail_decimation"]), st,
                                     node_name=self.get_name())
        except ValueError as exc:
            raise PlantConfigError(f"simulator: bad diagnostics thresholds: {exc}") from exc
        self.counters = CommandCounters()
        self._arbiter = CommandArbiter(self.counters)
        self._run = RunState(self.timing, st["command_timeout"], st["resend_period"],
                             st["smoke_test"], self.counters, time.monotonic())
        self._watchdog = Watchdog(st["watchdog_timeout"])
        self._hold = RealtimeHold(self._watchdog, self.counters)
        self._verdict = IntruderVerdict()
        # realtime: one due time per control period (k plant steps run together at its end)
        self.schedule = StepSchedule(self.rate.period, float(st["deadline_tolerance"]))
        self._report = RunReport(dt=self.dt, every=self.rate.every, session=self.session,
                                 run=self._run,
                                 counters=self.counters, schedule=self.schedule,
                                 watchdog=self._watchdog, verdict=self._verdict, plant=self.plant)
        self._throttle = LogThrottle()
        self._warn = VerdictWarnings(self._arbiter, str(st["command_interface"]), self._throttle)
        self._history = StepHistory(keep_history)
        self._sensors = self.plant.sensors()
        self._saturated = False  # the last step's
        #: the plant steps run but not published yet: (sensors, saturated, saturation changed)
        self._pending: list[tuple[Any, bool, bool]] = []
        #: realtime, stepped ahead: the control period m whose steps wait in _pending
        self._ahead: int | None = None
        self._summary_path = str(st["summary_path"])

        # -- ROS interfaces ------------------------------------------------------------------------
        self.live_view = open_live_view(st, self.dt, JOINT_NAMES, views, path_marker,
                                        self.get_fully_qualified_name())
        if self.live_view is not None:  # the trajectory's viewer pose: the desired path, errors
            self.create_subscription(PoseStamped, "setpoint/pose", _on_desired(self.live_view),
                                     GRAPH_QOS)
            self.get_logger().info(opened_line(self.live_view, str(st["foxglove_host"])))
        self._out = _Writers(self, self._report, views, st, self.dt, self.timing,
                             self.plant.disturbance.name, self.live_view)
        self._pub_state, self._pub_clock = self._out.state, self._out.clock
        self._pub_description = None  # /robot_description, latched: once, for late subscribers
        if st["publish_robot_description"]:
            self._pub_description = self.create_publisher(String, "robot_description",
                                                          DESCRIPTION_QOS)
            self._pub_description.publish(robot_description(self.robot))
        self._publishers_all = self._out.data
        #: the writers required_subscribers must subscribe to: with batching the batch alone
        #: (a recorder takes the data topics from it), else every data topic
        self._required_writers = ((self._out.batch,) if self._out.batch is not None
                                  else self._out.data)
        self.command_interface = str(st["command_interface"])
        self._translator = CommandTranslator(self.session, self.dt, JOINT_NAMES[:3],
                                             JOINT_NAMES[3:])
        self._sub_cmd, on_command = self._command_subscription(st)
        self._command_watch = CommandPublishers(self, self._verdict, self._sub_cmd.topic_name,
                                             self.session, self._status)
        self._gate = StartGate(self.timing, node_names(st, "required_subscribers"),
                               node_names(st, "required_clock_subscribers"),
                               st["start_after_clock_subscriber"], st["start_wait_timeout"],
                               st["command_timeout"])
        self._graph = _Graph(self)
        # timers: the steady tick, the graph check; realtime's dt timer (an executor we do not
        # drive) or the executable's own loop (rrr3_common.own_loop) once the clock runs
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(float(st["resend_period"]), self._tick, clock=self._steady)
        self._step_timer: Any = None
        self._driven = False  # spin_once drives this node (the executable): no dt timer
        self._own_loop = OwnLoop(self, [(self._sub_cmd, on_command, False)])
        self._graph_timer = self.create_timer(float(st["intruder_check_period"]),
                                              self.check_command_publishers, clock=self._steady)
        self.get_logger().info(
            f"simulator ready: timing={self.timing}, dt={self.dt} s, control rate "
            f"{self.rate.rate_hz:g} Hz (a sample every {self.rate.every} steps), duration="
            f"{dur if dur > 0 else 'unlimited'} s, disturbance={self.plant.disturbance.name}, "
            f"start pose {np.round(self.plant.state.pose, 4).tolist()}, session {self.session}")

    # ---- stepping -----------------------------------------------------------------------------
    def _command_subscription(self, st: Mapping[str, Any]) -> tuple[Any, Any]:
        """The subscription of ``command_interface`` and its callback."""
        msg_type, topic, callback = {
            FLOAT64_MULTI_ARRAY: (Float64MultiArray, st["forward_command_topic"], self._on_array),
            JOINT_STATE: (JointState, st["joint_command_topic"], self._on_joint_command),
        }.get(self.command_interface, (TorqueCommand, "actuators/command", self._on_command))
        return self.create_subscription(msg_type, str(topic), callback, GRAPH_QOS), callback

    def _torque(self, cmd: Command) -> np.ndarray:
        """The torque of a command (``VerdictWarnings.torque``); zeros for a rejected one, its
        warning logged (throttled)."""
        tau, line = self._warn.torque(cmd)
        if line is not None:
            self.get_logger().warning(line)
        return tau

    def _advance(self, tau: np.ndarray, release: bool = True) -> None:
        """One control period: ``rate.every`` plant steps with tau held (zero-order hold); each
        step's sample and truth published at once or, ``release`` false (realtime, stepped ahead
        of the period's due time), kept in order until ``_release``; then the next sample (or
        finish)."""
        for _ in range(self.rate.every):
            s0 = self._sensors
            try:
                res = self.plant.step(tau)
            except SimError as exc:
                self._stop(f"plant integration failed at step {s0.step}: {exc}")
                return
            self._history.record(s0, res)
            prev, self._saturated = self._saturated, bool(res.saturated)
            try:
                s = self.plant.sensors()
            except SimError as exc:
                self._stop(f"sensors undefined after step {s0.step}: {exc}")
                return
            self._sensors = s
            if self.n_steps and s.step >= self.n_steps:
                self._finish()
                return
            self._pending.append((s, self._saturated, self._saturated != prev))
            if release:
                self._release()

    def _release(self) -> None:
        """Publish the steps kept by ``_advance`` in their order: each its sample (a sample step:
        the controller's; else /clock), its truth, and the batch when due."""
        out, pending = self._out, self._pending
        while pending:
            s, saturated, changed = pending.pop(0)
            out.sample(s, self.rate.is_sample(s.step))
            out.truth(s, saturated, force_status=changed)
            out.flush_if_due()

    def _status(self, message: str) -> None:
        self._out.status_of(self._sensors, self._saturated, message)

    def _start(self) -> None:
        self._run.start(time.monotonic())
        s = self._sensors
        self._out.sample(s)
        self._out.truth(s, self._saturated, force_status=True,
                        message="started" if self.timing == "lockstep"
                        else "started: holding the start state until step 0 is answered")

    def _end(self) -> None:
        for t in (self._timer, self._step_timer, self._graph_timer):
            if t is not None:
                t.cancel()

    def _finish(self) -> None:
        self._release()
        self._run.finish(time.monotonic())
        self._end()
        s = self._sensors
        msg = self._report.done_message(s.step, s.t)
        self._out.clock_at(s.step, force_live=True)
        self._out.truth(s, self._saturated, force_status=True, message=msg)
        self._out.flush()  # the partial batch: nothing of the run stays behind
        if self._out.dec_diag and s.step % self._out.dec_diag:  # else truth() just did
            self._out.diagnostics(s)
        self.get_logger().info(msg)
        self.write_summary()

    def _stop(self, reason: str) -> None:
        self._release()
        self._run.stop(reason, time.monotonic())
        self._end()
        self.get_logger().error(reason)
        self._status("stopped: " + reason)
        self._out.flush()
        if self._out.dec_diag:
            self._out.diagnostics(self._sensors)
        self.write_summary()

    def halt(self, reason: str) -> None:
        """End the run from outside (the one-process cell's divergence stop): the timers end, a
        last status ``halted: <reason>`` goes out, the summary is written; ``stopped`` is then
        true, ``error`` stays None, ``halted`` holds the reason. Nothing once stopped."""
        if not self._run.halt(reason, time.monotonic()):
            return
        self._release()
        self._end()
        self.get_logger().warning(f"halted: {reason}")
        self._status("halted: " + reason)
        self._out.flush()
        self.write_summary()

    # ---- the run's summary (summary_path) -----------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The run's counters as the summary_path JSON holds them (``RunReport.summary``)."""
        profile = profile_of(self)  # RRR3_LOOP_PROFILE=1 (rrr3_common.own_loop)
        return {**self._report.summary(self._sensors.step, time.monotonic()),
                **({"loop_profile": profile.totals()} if profile is not None else {})}

    def write_summary(self) -> str | None:
        """Write ``summary()`` to summary_path atomically (``run_report.save_summary``); the
        path, or None when summary_path is '' or the write failed (logged)."""
        path, error = save_summary(self._summary_path, self.summary)
        if error is not None:
            self.get_logger().error(error)
        return path

    def destroy_node(self) -> None:
        """Write the summary (every exit path ends here: done, stopped, SIGINT/SIGTERM through
        rrr3_common.entry_point.run_node's finally, the one-process cell), then destroy."""
        self._run.close(time.monotonic())
        self.flush_batch()
        self.write_summary()
        if self.live_view is not None:
            self.live_view.close()
        super().destroy_node()

    # ---- start-up and the steady timer ----------------------------------------------------------
    def missing_subscribers(self) -> list[str]:
        """What keeps ``required_subscribers`` from being met (``StartGate.missing``) on the
        topics this node publishes. [] when all are there."""
        return self._gate.missing(self._graph, self._required_writers, self._gate.required)

    def _tick(self) -> None:
        """The steady timer (every resend_period): what ``RunState.tick`` asks for."""
        now = time.monotonic()
        tick = self._run.tick(now)
        if tick is Tick.STARTUP:
            decision = self._gate.decide(now - self._run.t_created, self._gate.blockers(
                self._graph, self._pub_state, self._pub_clock, self._required_writers))
            if decision.start:
                self._start()
            elif decision.stop is not None:
                self._stop(decision.stop)
            elif decision.waiting is not None and self._throttle.allow("waiting"):
                self.get_logger().info(decision.waiting)
        elif tick is Tick.SMOKE:  # the executables contract: a run of its own, at once
            self._start()
            self._start_clock(now, "smoke_test: no start-up wait, no controller needed (the "
                                   "watchdog applies zero torque)")
        elif tick is Tick.TIMEOUT:
            s = self._sensors
            self._stop(self._run.timeout_reason(s.step, s.t, self._pub_state.topic_name,
                                                self._pub_state.get_subscription_count()))
        elif tick is Tick.RESEND:
            self._out.sample(self._sensors)

    # ---- commands (both timings) ---------------------------------------------------------------
    def flush_batch(self) -> None:
        """Publish the partial batch (record_batch_steps) now: the run's end, SIGINT (on_exit),
        destroy_node; nothing without batching or when it is empty."""
        if self.context.ok():
            self._release()
            self._out.flush()

    def _on_command(self, msg: TorqueCommand) -> None:
        self._out.command(msg)
        self._judge(Command(msg.session, msg.step, msg.effort))

    def _on_array(self, msg: Float64MultiArray) -> None:
        if not self._run.stopped:
            self._judge(self._translator.from_array(msg.data, self._sensors.step))

    def _on_joint_command(self, msg: JointState) -> None:
        if not self._run.stopped:
            self._judge(self._translator.from_joint_state(msg.name, msg.effort,
                                                          msg_stamp_ns(msg.header.stamp)))

    def _judge(self, msg: Command) -> None:
        """A command of any interface: the arbiter's verdict and what follows from it."""
        if self._run.stopped:
            return
        k = self._sensors.step
        verdict = self._arbiter.judge(msg.session, msg.step, k, self._run.started)
        if verdict is Verdict.CURRENT:
            if self._verdict.note_session_command():
                self._command_watch.pair()
            if self.timing == "realtime":
                now = time.monotonic()  # the answer is held from the next step on (fresh)
                self._hold.answer(msg.step, self._torque(msg), now)
                if not self._run.clock_running:  # the answer to sample 0: the schedule's origin
                    self._start_clock(now, f"step 0 answered after "
                                           f"{now - self._run.last_progress:.3f} s of holding "
                                           "the start state")
                return
            self._advance(self._torque(msg))
            # the next sample is out: command_timeout counts from here, not from before the step
            # (a step that compiles a kernel, tens of seconds on a loaded machine, is not the
            # controller's silence)
            self._run.progress(time.monotonic())
        else:  # refused (another session), future (never sampled) or stale (passed)
            line = self._warn.of(verdict, msg, k, self._verdict.command_publishers)
            if line is not None:
                self.get_logger().warning(line)
            # realtime holds a late answer's torque if it is newer (no fresh command for step k)
            if verdict is Verdict.STALE and self.timing == "realtime" \
                    and self._run.clock_running and self._hold.late(msg.step, time.monotonic()):
                self._hold.hold_late(msg.step, self._torque(msg))

    def check_command_publishers(self) -> list[str]:
        """The graph check (``CommandPublishers.check``): the new intruders."""
        return self._command_watch.check()

    # ---- realtime -----------------------------------------------------------------------------
    def _start_clock(self, now: float, why: str) -> None:
        """The realtime schedule's origin t0 = now; stepping from here on."""
        self._run.start_clock(now)
        self._watchdog.feed(now)
        self.schedule.start(now)
        self._timer.cancel()
        if not self._driven:  # an executor we do not drive (the one-process cell): a dt timer
            self._step_timer = self.create_timer(self.rate.period, self._realtime_tick,
                                                 clock=self._steady)
        self.get_logger().info(f"clock running: {why}")
        self._status("clock running")

    def spin_once(self, executor) -> None:
        """One turn of ``run_node``'s spin loop: ``executor.spin_once`` but in realtime with the
        clock running; then the node waits for its commands on a wait set of the command
        subscription alone up to the next control period's due time, steps ahead as soon as the
        period's answer is in (``_step_ahead``) and publishes on time (rrr3_common.own_loop), the
        executor getting a non-blocking turn every own_loop.SERVICE_PERIOD_S (docs/nodes.md, "Real
        time across processes")."""
        self._driven = True
        run = self._run
        if self.timing != "realtime" or not run.clock_running or run.stopped:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        loop = self._own_loop
        if loop.serve(executor) and run.stopped:
            return
        stop: Callable[[], bool] = lambda: run.stopped  # noqa: E731
        due = self.schedule.due(self._ahead if self._ahead is not None
                                else self.rate.sample_index(self._sensors.step))
        if due > time.monotonic():
            loop.wait(due - time.monotonic())
            loop.take(stop=stop)
            if self._ahead is None and self._hold.fresh and not run.stopped \
                    and time.monotonic() < due and not self._last_period():
                loop.compute(self._step_ahead)
            if time.monotonic() < due:
                return
        else:  # the tick is late: what came meanwhile is this step's, if it is its answer
            loop.take(stop=stop)
        loop.compute(self._realtime_tick)

    def _last_period(self) -> bool:
        """The current control period ends the run (its end is published as it runs)."""
        return bool(self.n_steps) and self._sensors.step + self.rate.every >= self.n_steps

    def _watch(self, now: float) -> None:
        """The watchdog at a step at wall time ``now`` (``RealtimeHold.check``), its change
        logged and in a status."""
        change = self._hold.check(now, self._sensors.t)
        if change is Change.TRIPPED:
            self.get_logger().error(self._warn.watchdog_tripped(self._watchdog, now,
                                                                self._sensors.t))
            self._status("watchdog tripped: zero torque")
        elif change is Change.CLEARED:
            self.get_logger().info("watchdog: commands are back")

    def _step_ahead(self) -> None:
        """Realtime, the answer to the current sample in before the period's due time: run the
        period's plant steps now (the same torque, the same steps as at the due time), their
        messages kept until the due time (``_realtime_tick`` releases them), so the next sample
        leaves on time without the step's compute in front of it (docs/processes.md)."""
        self._watch(time.monotonic())
        self._ahead = self.rate.sample_index(self._sensors.step)
        self._advance(self._hold.take(), release=False)

    def _realtime_tick(self) -> None:
        """Every due control period (catching up, at most MAX_CATCH_UP per call, when the timer
        was late): the steps run ahead released, or the period's steps run now."""
        n = 0
        while not self._run.stopped and n < MAX_CATCH_UP:
            now = time.monotonic()
            if self._ahead is not None:
                m = self._ahead
                if now < self.schedule.due(m):
                    return
                self.schedule.record(m, now)
                self._ahead = None
                self._release()
                n += 1
                continue
            m = self.rate.sample_index(self._sensors.step)
            if now < self.schedule.due(m):
                return
            self.schedule.record(m, now)
            self._watch(now)
            self._advance(self._hold.take())
            n += 1

    # ---- results ------------------------------------------------------------------------------
    def history(self) -> dict[str, np.ndarray]:
        """Per-step arrays (keep_history=True): t (N,), pose, pose_dot, disturbance (N, 3) at t_k
        before step k, applied_torque (N, 3) held over [t_k, t_k+1], saturated (N,)."""
        return self._history.arrays()

    def history_rows(self) -> Mapping[str, Sequence[Any]]:
        """The live per-step lists behind ``history()`` (no copy; read them, never change them):
        a watcher of the run (the cell's divergence stop) reads the new rows after each spin."""
        return self._history.rows()


def _on_exit(node: SimulatorNode, _reason: str) -> None:
    """run_node's on_exit: the run is over (done, stopped, signal); before the node and its
    writers go, wait (bounded, EXIT_ACK_TIMEOUT_S) until every matched reader acknowledged what
    was published, so that a separate recorder gets the last step (a process that exits at once
    takes its unsent or unrepaired samples with it). The partial batch goes out first."""
    node.flush_batch()
    wait_for_acks_on_exit(node, node._publishers_all, EXIT_ACK_TIMEOUT_S)


def main(args: list | None = None) -> int:
    """``ros2 run rrr3_sim simulator [--ros-args ...]``: spin until done (0) or stopped (1); a
    refused start (bad or unknown parameter) exits 2 (rrr3_common.entry_point.run_node)."""
    return run_node(SimulatorNode, "simulator", args, startup_errors=(SimError, ModelError),
                    runtime_errors=(SimError, ModelError), finished=lambda n: n.stopped,
                    exit_code=lambda n: 0 if n.error is None else 1,
                    spin_once=lambda n, executor: n.spin_once(executor), on_exit=_on_exit)


if __name__ == "__main__":
    raise SystemExit(main())
