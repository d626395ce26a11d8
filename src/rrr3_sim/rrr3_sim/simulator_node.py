"""The ``simulator`` node: a thin ROS 2 shell around ``rrr3_sim.plant.Plant``.

Publishes (stamped with simulation time t_k = k dt; relative names, so ``-r __ns:=/cell2`` moves
them all; without a namespace ``/clock`` ...): ``clock``, ``actuators/state``
(rrr3_msgs/ActuatorState, step k, this run's ``session``), ``platform/state`` (ground truth),
``disturbance`` (applied), ``joint_states`` (9 joints: positions, velocities, efforts;
decimated), ``simulator/status`` (decimated, and on every event); standard types for viewers
(rrr3_sim.standard_outputs, rates in simulation time): ``robot_markers`` and ``platform/pose``
(``marker_rate``), ``diagnostics`` (``diagnostics_rate``, and when the run ends). Subscribes
``actuators/command`` (rrr3_msgs/TorqueCommand; ``step`` and ``session`` echo the sample it
answers).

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
required_subscribers, summary_path...); every one declared with a descriptor, an
unknown override refused.
"""

from __future__ import annotations

import dataclasses
import json
import os
import secrets
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from rrr3_common.entry_point import run_node
from rrr3_common.own_loop import OwnLoop
from rrr3_common.params import (
    ROBOT_SPECS,
    ParameterValidator,
    ParamSpec,
    declare_dataclass,
    declare_parameters,
    load_node_settings,
    load_specs,
    read_parameters,
    refuse_undeclared,
)
from rrr3_common.qos import EXIT_ACK_TIMEOUT_S, GRAPH_QOS, STREAM_QOS, wait_for_acks_on_exit
from rrr3_common.stamps import decimation, set_stamp, stamp_ns
from rrr3_model.errors import ModelError
from rrr3_model.params import RobotParams, load_robot_params
from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, SimulatorStatus, TorqueCommand

from .disturbance import disturbance_parameters, flat_disturbance_config
from .errors import PlantConfigError, SimError
from .plant import Plant, PlantConfig, StepResult, load_plant_config, plant_schema
from .sensor_models import SensorModel, load_sensor_config, sensor_schema
from .standard_outputs import SimulatorOutputs
from .step_schedule import StepSchedule

__all__ = ["SimulatorNode", "TIMING_MODES", "JOINT_NAMES", "disturbance_parameters",
           "subscriber_matches", "draw_session", "MAX_CATCH_UP", "main"]

TIMING_MODES = ("lockstep", "realtime")
_TRANSIENT_LOCAL = DurabilityPolicy.TRANSIENT_LOCAL  # a subscriber our volatile writers never match

#: Names of the nine joints of /joint_states (order of rrr3_model.kinematics.joint_angles).
JOINT_NAMES = tuple([f"active_joint_{i}" for i in (1, 2, 3)]
                    + [f"passive_joint_{i}" for i in (1, 2, 3)]
                    + [f"platform_joint_{i}" for i in (1, 2, 3)])

#: Descriptors of the PlantConfig fields (rrr3_sim/config/plant.yaml; the disturbance mapping is
#: declared flat, disturbance.*: rrr3_sim/config/disturbance_parameters.yaml).
_PLANT_SPECS: Mapping[str, ParamSpec] = plant_schema().specs
_DIST_SPECS: Mapping[str, ParamSpec] = load_specs("rrr3_sim", "disturbance_parameters").specs

#: Realtime: at most this many overdue steps are run back to back in one timer call.
MAX_CATCH_UP = 10
#: Repeated warnings (bad, refused, stale commands...): at most one line per kind this often [s].
LOG_THROTTLE_S = 1.0
#: Graph checks a publisher may stay without a node name before it is reported as it is.
UNNAMED_CHECKS = 3
_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of an endpoint whose node is not known (yet)
#: spin_once: the executor's turn when it waits for anything [s wall] (run_node's granularity).
SPIN_TIMEOUT_S = 0.5


def draw_session() -> int:
    """A run token: a random non-zero uint64 from the OS's entropy (secrets), one per run."""
    while True:
        token = secrets.randbits(64)
        if token:
            return token


def _warm_up(config: PlantConfig, robot: RobotParams) -> None:
    """Step a throwaway plant of the same configuration (plain and saturated torque) so that the
    compiled kernels (numba: loaded from its cache at the first call, tens to hundreds of ms, or
    compiled after a build, seconds to a minute) are ready before the node says it is ready: a
    realtime run's first steps keep their period and a lockstep run's first step does not stall
    the samples. The run's own plant is not touched. A failure here is left to the real first
    step."""
    try:
        p = Plant(config, robot)
        p.reset(config.initial_pose, config.initial_velocity)
        p.step(np.zeros(3))
        p.step(10.0 * np.asarray(config.torque_limit, dtype=float))
        p.sensors()
    except SimError:
        pass


def _node_names(settings: Mapping[str, Any], key: str) -> tuple:
    """The node names of the string-array parameter ``key`` ('name' or '/namespace/name');
    SimError for one that is neither."""
    names = tuple(str(n) for n in settings[key])
    bad = [n for n in names if not n or n.endswith("/") or (not n.startswith("/") and "/" in n)]
    if bad:
        raise SimError(f"{key}: {bad!r} are not node names ('name' or '/namespace/name')")
    return names


def subscriber_matches(required: str, node_namespace: str, node_name: str) -> bool:
    """Whether the node ``node_namespace``/``node_name`` is the ``required`` one: '/ns/name' (or
    '/name') exactly, a plain 'name' in any namespace."""
    if required.startswith("/"):
        return required == node_namespace.rstrip("/") + "/" + node_name
    return required == node_name


class SimulatorNode(Node):
    """The simulator node (see the module docstring).

    Keyword arguments go to ``rclpy.node.Node`` (``context``, ``parameter_overrides``,
    ``cli_args``...). ``keep_history=True`` keeps per-step arrays in memory (``history()``) for the
    one-process cell and the tests; it publishes nothing more. Attributes ``done`` (bool) and
    ``error`` (str or None) tell how the run ended.
    """

    def __init__(self, node_name: str = "simulator", *, keep_history: bool = False, **kwargs: Any):
        super().__init__(node_name, **kwargs)
        robot0 = load_robot_params()
        plant0 = load_plant_config()
        own = load_node_settings("rrr3_sim", "simulator_node")
        sensors0 = sensor_schema()
        specs = {**{"robot." + k: v for k, v in ROBOT_SPECS.items()}, **_PLANT_SPECS,
                 **{"disturbance." + k: v for k, v in _DIST_SPECS.items()},
                 **{"sensors." + k: v for k, v in sensors0.specs.items()}, **own.specs}
        self._validator = ParameterValidator(specs)
        robot_names = declare_dataclass(self, robot0, ROBOT_SPECS, prefix="robot.")
        self.robot = RobotParams(**read_parameters(self, robot_names, "robot.", self._validator))
        # every PlantConfig field but the disturbance mapping (declared flat below); a new field
        # without a ParamSpec fails here loudly
        plant_defaults = {f.name: getattr(plant0, f.name) for f in dataclasses.fields(PlantConfig)
                          if f.name != "disturbance"}
        if not plant_defaults["initial_pose"]:  # [] in plant.yaml: this robot's home pose
            plant_defaults["initial_pose"] = tuple(float(v) for v in self.robot.home_pose)
        plant_names = declare_parameters(self, plant_defaults, _PLANT_SPECS)
        dist_names = declare_parameters(self, disturbance_parameters(plant0.disturbance),
                                        _DIST_SPECS,
                                        prefix="disturbance.")
        sensor_names = declare_parameters(self, sensors0.defaults, sensors0.specs,
                                          prefix="sensors.")
        sim_names = declare_parameters(self, own.defaults, own.specs)
        self.add_on_set_parameters_callback(self._validator)
        refuse_undeclared(self)

        # -- read once, build the core (package errors are reported at the node boundary: main) --
        pv = read_parameters(self, plant_names, "", self._validator)
        dist = flat_disturbance_config(
            read_parameters(self, dist_names, "disturbance.", self._validator))
        self.plant_config = PlantConfig(**pv, disturbance=dist)
        self.settings = read_parameters(self, sim_names, "", self._validator)
        self.sensor_config = load_sensor_config(
            **read_parameters(self, sensor_names, "sensors.", self._validator))
        self.plant = Plant(self.plant_config, self.robot,
                           sensor_model=SensorModel(self.sensor_config, self.plant_config.dt))
        self.plant.reset(self.plant_config.initial_pose, self.plant_config.initial_velocity)
        _warm_up(self.plant_config, self.robot)
        self.dt = self.plant_config.dt
        self.timing = self.settings["timing"]
        dur = float(self.settings["duration"])
        self.n_steps = int(round(dur / self.dt)) if dur > 0 else 0
        self._dec = {k: int(self.settings[k + "_decimation"]) for k in
                     ("clock", "platform", "disturbance", "joint_state", "status")}
        self._dec_markers = decimation(self.settings["marker_rate"], self.dt)  # 0 = off
        self._dec_diag = decimation(self.settings["diagnostics_rate"], self.dt)
        try:
            self._views = SimulatorOutputs(self.robot, JOINT_NAMES,
                                           int(self.settings["marker_trail_length"]),
                                           int(self.settings["marker_trail_decimation"]),
                                           self.settings, node_name=self.get_name())
        except ValueError as exc:
            raise PlantConfigError(f"simulator: bad diagnostics thresholds: {exc}") from exc

        # -- ROS interfaces ----------------------------------------------------------------------
        # relative names (docs/nodes.md): '-r __ns:=/cell2' moves them all; no namespace: /clock...
        # writers keep STREAM_DEPTH samples: a separate recorder starved of CPU is repaired from
        # them (rrr3_common.qos); the command subscription stays GRAPH_QOS
        self._pub_clock = self.create_publisher(ClockMsg, "clock", STREAM_QOS)
        self._pub_state = self.create_publisher(ActuatorState, "actuators/state", STREAM_QOS)
        self._pub_platform = self.create_publisher(PlatformState, "platform/state", STREAM_QOS)
        self._pub_dist = self.create_publisher(Disturbance, "disturbance", STREAM_QOS)
        self._pub_joints = self.create_publisher(JointState, "joint_states", STREAM_QOS)
        self._pub_status = self.create_publisher(SimulatorStatus, "simulator/status", STREAM_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, "robot_markers", GRAPH_QOS)
        self._pub_pose = self.create_publisher(PoseStamped, "platform/pose", GRAPH_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", GRAPH_QOS)
        self._sub_cmd = self.create_subscription(TorqueCommand, "actuators/command",
                                                 self._on_command, GRAPH_QOS)
        self._publishers_all = (self._pub_clock, self._pub_state, self._pub_platform,
                                self._pub_dist, self._pub_joints, self._pub_status)
        # not in _publishers_all (required_subscribers): the viewers' topics (issue 10:
        # robot_markers, platform/pose, diagnostics) are not waited for; a late recorder may miss
        # their first messages, never a data topic's
        self._required = _node_names(self.settings, "required_subscribers")
        self._required_clock = _node_names(self.settings, "required_clock_subscribers")
        self._m_clock, self._m_state, self._m_platform = (ClockMsg(), ActuatorState(),
                                                          PlatformState())
        self._m_dist, self._m_status = Disturbance(), SimulatorStatus()
        self._m_dist.model = self.plant.disturbance.name
        self._m_status.timing = self.timing
        self._state_first = self.timing == "realtime"

        # -- run state ---------------------------------------------------------------------------
        self.done = False
        self.error: str | None = None
        self.halted: str | None = None  # the run ended from outside (halt), not an error
        self.started = False          # sample 0 published (lockstep: the run is on)
        self.clock_running = False    # realtime: the wall-clock schedule runs (step 0 answered)
        self.session = draw_session()
        self._m_state.session = self.session
        self._m_status.session = self.session
        self.rejected_commands = 0
        self.refused_commands = 0
        self.stale_commands = 0
        self.missed_commands = 0
        self.resends = 0
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.first_watchdog_trip_time: float | None = None  # [s of simulation]
        #: fully qualified names of the nodes seen publishing on the command topic (graph), and of
        #: those among them that are not the paired controller
        self.command_publishers: list[str] = []
        self.intruders: list[str] = []
        self._paired: str | None = None
        self._session_seen = False    # a command of this session came (the pairing may follow)
        self._unnamed_checks = 0
        #: endpoint gids of writers reported without a name (check_command_publishers)
        self._nameless_reported: set = set()
        self._log_next: dict[str, float] = {}
        self._tau = np.zeros(3)
        self._tau_step = -1           # realtime: the sample the held torque answers
        self._fresh = False
        self._sensors = self.plant.sensors()
        self._last_result: StepResult | None = None
        self._prev_saturated = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._t_created = time.monotonic()
        self._last_progress = self._t_created
        self._last_cmd_wall: float | None = None
        self._t_run: float | None = None      # wall time of the first step's origin
        self._t_end: float | None = None      # wall time the run ended (done or stopped)
        self.schedule = StepSchedule(self.dt, float(self.settings["deadline_tolerance"]))
        self._summary_path = str(self.settings["summary_path"])
        self._keep = keep_history
        self._hist: dict[str, list[Any]] = {k: [] for k in
                                                    ("t", "pose", "pose_dot", "disturbance",
                                                     "applied_torque",
                                                     "saturated")}
        period = float(self.settings["resend_period"])
        tick = self._lockstep_tick if self.timing == "lockstep" else self._hold_tick
        self._timer = self.create_timer(period, tick, clock=self._steady)
        self._step_timer: Any = None  # realtime: the dt timer, made when the clock starts
        self._driven = False          # spin_once drives this node (the executable): no dt timer
        # realtime with the clock running: the executable's own loop (rrr3_common.own_loop)
        self._own_loop = OwnLoop(self, [(self._sub_cmd, self._on_command, False)])
        self._graph_timer = self.create_timer(float(self.settings["intruder_check_period"]),
                                              self.check_command_publishers, clock=self._steady)
        self.get_logger().info(
            f"simulator ready: timing={self.timing}, dt={self.dt} s, duration="
            f"{dur if dur > 0 else 'unlimited'} s, disturbance={self.plant.disturbance.name}, "
            f"start pose {np.round(self.plant.state.pose, 4).tolist()}, session {self.session}")

    @property
    def deadline_misses(self) -> int:
        """Realtime steps that started later than due + deadline_tolerance (StepSchedule)."""
        return self.schedule.misses

    # ---- publishing ---------------------------------------------------------------------------
    def _stamp_ns(self, k: int) -> int:
        # t_k = k dt, the rounding every node uses (rrr3_common.stamps)
        return stamp_ns(k * self.dt)

    def _publish_sample(self, s) -> None:
        """The essential per-step messages: /clock and /actuators/state of sensors ``s``
        (realtime: the state first, it is the controller's critical path; lockstep: as ever)."""
        ns = self._stamp_ns(s.step)
        m = self._m_state
        set_stamp(m.header.stamp, ns)
        m.step = s.step
        m.position[:] = s.joint_position
        m.velocity[:] = s.joint_velocity
        m.acceleration[:] = s.joint_acceleration
        m.effort[:] = s.joint_effort
        if self._state_first:
            self._pub_state.publish(m)
        if s.step % self._dec["clock"] == 0:
            set_stamp(self._m_clock.clock, ns)
            self._pub_clock.publish(self._m_clock)
        if not self._state_first:
            self._pub_state.publish(m)

    def _publish_truth(self, s, force_status: bool = False, message: str = "") -> None:
        """Ground truth, joint states and status of sensors ``s`` (each with its decimation)."""
        ns = self._stamp_ns(s.step)
        k = s.step
        if k % self._dec["platform"] == 0 or force_status:
            m = self._m_platform
            set_stamp(m.header.stamp, ns)
            m.pose[:] = s.pose
            m.velocity[:] = s.pose_dot
            m.acceleration[:] = s.pose_ddot
            self._pub_platform.publish(m)
        if k % self._dec["disturbance"] == 0 or force_status:
            m = self._m_dist
            set_stamp(m.header.stamp, ns)
            m.effort[:] = s.disturbance
            self._pub_dist.publish(m)
        if k % self._dec["joint_state"] == 0:
            self._pub_joints.publish(self._views.fill_joint_state(s, ns))
        if self._dec_markers and k % self._dec_markers == 0:
            self._pub_markers.publish(self._views.fill_markers(s, ns))
            self._pub_pose.publish(self._views.fill_pose(s, ns))
        if self._dec_diag and k % self._dec_diag == 0:
            self._publish_diagnostics(s)
        if k % self._dec["status"] == 0 or force_status:
            self._publish_status(s, message)

    def _publish_status(self, s, message: str = "") -> None:
        m = self._m_status
        set_stamp(m.header.stamp, self._stamp_ns(s.step))
        m.step = s.step
        m.rejected_commands = self.rejected_commands
        m.saturated_steps = self.plant.saturated_steps
        m.deadline_misses = self.deadline_misses
        m.missed_commands = self.missed_commands
        m.refused_commands = self.refused_commands
        m.stale_commands = self.stale_commands
        m.watchdog_trips = self.watchdog_trips
        m.clock_running = self.clock_running if self.timing == "realtime" else self.started
        m.command_publishers = list(self.command_publishers)
        m.intruders = list(self.intruders)
        m.saturated = bool(self._last_result.saturated) if self._last_result is not None else False
        m.watchdog_tripped = self.watchdog_tripped
        # the plant's, at every accepted state
        m.singularity_margin = float(min(s.singularity_margins))
        m.message = message
        self._pub_status.publish(m)

    def _publish_diagnostics(self, s) -> None:
        state = ("stopped" if self.error is not None else "done" if self.done else
                 "running" if self.started else "waiting")
        values = {"deadline_misses": self.deadline_misses, "missed_commands": self.missed_commands,
                  "stale_commands": self.stale_commands,
                  "watchdog_tripped": self.watchdog_tripped, "timing": self.timing,
                  "rejected_commands": self.rejected_commands,
                  "refused_commands": self.refused_commands, "intruders": bool(self.intruders),
                  "saturated_steps": self.plant.saturated_steps,
                  "singularity_margin": float(min(s.singularity_margins)), "state": state,
                  "error": self.error or ""}
        self._pub_diag.publish(self._views.fill_diagnostics(values, self._stamp_ns(s.step)))

    # ---- stepping -----------------------------------------------------------------------------
    def _validated_torque(self, msg) -> np.ndarray | None:
        """The (3,) torque of a TorqueCommand, or None (logged, counted) when ``effort`` (an
        unbounded float64[] on the wire) does not hold exactly 3 finite values."""
        try:
            tau = np.array(msg.effort, dtype=float)
        except (TypeError, ValueError):
            tau = None
        if tau is not None and tau.shape == (3,) and np.isfinite(tau).all():
            return tau
        self.rejected_commands += 1
        n = "?" if tau is None else tau.size
        why = ("not numbers" if tau is None else f"{n} values instead of 3" if tau.shape != (3,)
               else "NaN or inf")
        if self._throttled("rejected"):
            shown = list(msg.effort)[:6]
            self.get_logger().warning(
                f"rejected torque command for step {msg.step} ({why}: {shown!r}"
                f"{'...' if tau is not None and tau.size > 6 else ''}); zero torque for that step "
                f"({self.rejected_commands} rejected so far)")
        return None

    def _advance(self, tau: np.ndarray) -> None:
        """One plant step with tau held; publish the new sample (or finish)."""
        s0 = self._sensors
        try:
            res = self.plant.step(tau)
        except SimError as exc:
            self._stop(f"plant integration failed at step {s0.step}: {exc}")
            return
        self._last_result = res
        if self._keep:
            h = self._hist
            h["t"].append(s0.t)
            h["pose"].append(s0.pose)
            h["pose_dot"].append(s0.pose_dot)
            h["disturbance"].append(s0.disturbance)
            h["applied_torque"].append(res.applied_torque)
            h["saturated"].append(res.saturated)
        try:
            s = self.plant.sensors()
        except SimError as exc:
            self._stop(f"sensors undefined after step {s0.step}: {exc}")
            return
        self._sensors = s
        if self.n_steps and s.step >= self.n_steps:
            self._finish()
            return
        self._publish_sample(s)
        prev = self._prev_saturated
        self._prev_saturated = res.saturated
        self._publish_truth(s, force_status=res.saturated != prev)  # status on every change

    def _start(self) -> None:
        self.started = True
        self._last_progress = time.monotonic()
        if self.timing == "lockstep":
            self._t_run = self._last_progress
        s = self._sensors
        self._publish_sample(s)
        self._publish_truth(s, force_status=True, message="started" if self.timing == "lockstep"
                            else "started: holding the start state until step 0 is answered")

    def _end_timers(self) -> None:
        for t in (self._timer, self._step_timer, self._graph_timer):
            if t is not None:
                t.cancel()

    def _finish(self) -> None:
        self.done = True
        self._t_end = time.monotonic()
        self._end_timers()
        s = self._sensors
        msg = (f"done: {s.step} steps, t = {s.t:.6f} s; rejected commands "
               f"{self.rejected_commands}, "
               f"saturated steps {self.plant.saturated_steps}, deadline misses "
               f"{self.deadline_misses}, "
               f"missed commands {self.missed_commands}, refused commands {self.refused_commands}, "
               f"stale commands {self.stale_commands}, watchdog trips {self.watchdog_trips}")
        set_stamp(self._m_clock.clock, self._stamp_ns(s.step))
        self._pub_clock.publish(self._m_clock)
        self._publish_truth(s, force_status=True, message=msg)
        if self._dec_diag and s.step % self._dec_diag:  # else _publish_truth just did
            self._publish_diagnostics(s)
        self.get_logger().info(msg)
        self.write_summary()

    def _stop(self, reason: str) -> None:
        self.error = reason
        self._t_end = time.monotonic()
        self._end_timers()
        self.get_logger().error(reason)
        self._publish_status(self._sensors, "stopped: " + reason)
        if self._dec_diag:
            self._publish_diagnostics(self._sensors)
        self.write_summary()

    def _throttled(self, key: str) -> bool:
        """True at most once per LOG_THROTTLE_S for ``key``, checked before a message is built:
        rclpy's own throttle looks up the caller's frame and file on every call (~0.1 ms here),
        too dear for a line that may come every step."""
        now = time.monotonic()
        if now < self._log_next.get(key, 0.0):
            return False
        self._log_next[key] = now + LOG_THROTTLE_S
        return True

    def halt(self, reason: str) -> None:
        """End the run from outside (the one-process cell's divergence stop): the timers end, a
        last status ``halted: <reason>`` goes out, the summary is written; ``stopped`` is then
        true, ``error`` stays None, ``halted`` holds the reason. Nothing once stopped."""
        if self.stopped:
            return
        self.halted = reason
        self._t_end = time.monotonic()
        self._end_timers()
        self.get_logger().warning(f"halted: {reason}")
        self._publish_status(self._sensors, "halted: " + reason)
        self.write_summary()

    @property
    def stopped(self) -> bool:
        """True once the run ended (done, error or halted)."""
        return self.done or self.error is not None or self.halted is not None

    # ---- the run's summary (I3) ---------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The run's counters as the summary_path JSON holds them (docs/nodes.md): steps, sim_time
        [s], wall_time [s] (from the first step's origin: lockstep the first sample, realtime the
        clock start; null before), real_time_factor, the command and deadline counters, lateness
        p50/p99/max [ms] (realtime; null otherwise), done, error, halted (the reason of a
        ``halt``, else null), session, intruders."""
        s = self._sensors
        wall = None
        if self._t_run is not None:
            wall = (self._t_end if self._t_end is not None else time.monotonic()) - self._t_run
        sim_t = s.step * self.dt
        out = {"steps": int(s.step), "sim_time": sim_t, "wall_time": wall,
               "real_time_factor": (sim_t / wall) if wall else None,
               "missed_commands": self.missed_commands, "deadline_misses": self.deadline_misses,
               "rejected_commands": self.rejected_commands,
               "refused_commands": self.refused_commands, "stale_commands": self.stale_commands,
               "watchdog_trips": self.watchdog_trips,
               "first_watchdog_trip_time": self.first_watchdog_trip_time,
               **self.schedule.summary(),
               "done": bool(self.done), "error": self.error, "halted": self.halted,
               "session": int(self.session),
               "intruders": list(self.intruders),
               "command_publishers": list(self.command_publishers),
               "timing": self.timing, "dt": self.dt, "started": self.started,
               "clock_running": self.clock_running if self.timing == "realtime" else self.started,
               "resends": self.resends, "saturated_steps": int(self.plant.saturated_steps)}
        return out

    def write_summary(self) -> str | None:
        """Write ``summary()`` to summary_path atomically (a temporary file in the same folder, then
        rename); returns the path, or None when summary_path is ''. An OSError is logged."""
        if not self._summary_path:
            return None
        path = self._summary_path
        try:
            folder = os.path.dirname(os.path.abspath(path))
            os.makedirs(folder, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".summary_", suffix=".json", dir=folder)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(self.summary(), f, indent=2)
            os.replace(tmp, path)
        except OSError as exc:
            self.get_logger().error(f"cannot write summary_path {path!r}: {exc}")
            return None
        return path

    def destroy_node(self) -> None:
        """Write the summary (every exit path ends here: done, stopped, SIGINT/SIGTERM through
        rrr3_common.entry_point.run_node's finally, the one-process cell), then destroy."""
        if self._t_end is None:
            self._t_end = time.monotonic()
        self.write_summary()
        super().destroy_node()

    # ---- start-up -----------------------------------------------------------------------------
    def missing_subscribers(self) -> list[str]:
        """What keeps ``required_subscribers`` from being met: one 'name on topic' per required
        node (see ``subscriber_matches``) that the graph does not show subscribed to a topic this
        node publishes, or 'topic: n of m subscribers matched' while DDS has not yet matched every
        (QoS-compatible) subscriber the graph shows. [] when all are there."""
        return self._missing_on(self._publishers_all, self._required)

    def _missing_on(self, publishers: Sequence[Any], required: Sequence[str],
                    counts: bool = True) -> list[str]:
        """``missing_subscribers`` for the nodes ``required`` on the topics of ``publishers``;
        without ``counts`` the 'n of m subscribers matched' lines are left out."""
        out: list[str] = []
        if not required:
            return out
        for pub in publishers:
            topic = pub.topic_name
            infos = self.get_subscriptions_info_by_topic(topic)
            present = [(i.node_namespace, i.node_name) for i in infos]
            out += [f"{r} on {topic}" for r in required
                    if not any(subscriber_matches(r, ns, n) for ns, n in present)]
            need = sum(1 for i in infos if i.qos_profile.durability != _TRANSIENT_LOCAL)
            have = pub.get_subscription_count()
            if counts and have < need:
                out.append(f"{topic}: {have} of {need} subscribers matched")
        return out

    def _start_blockers(self) -> list[str]:
        """Why the first step may not run yet ([] = it may): the controller's /actuators/state
        subscription, the /clock one (start_after_clock_subscriber), required_subscribers,
        required_clock_subscribers."""
        why = []
        if self._pub_state.get_subscription_count() == 0:
            why.append(f"nothing subscribes to {self._pub_state.topic_name}")
        if self.settings["start_after_clock_subscriber"] and \
                self._pub_clock.get_subscription_count() == 0:
            why.append(f"nothing subscribes to {self._pub_clock.topic_name}")
        missing = self.missing_subscribers()
        if missing:
            why.append("required_subscribers " + ", ".join(missing))
        # /clock's 'n of m subscribers matched' is already among required_subscribers' lines
        missing = self._missing_on((self._pub_clock,), self._required_clock,
                                   counts=not self._required)
        if missing:
            why.append("required_clock_subscribers " + ", ".join(missing))
        return why

    def _wait_to_start(self, now: float) -> bool:
        """Before the first step (both timings): True when it may start; else stop with a clear
        error after command_timeout, and log (throttled) who is missing."""
        why = self._start_blockers()
        if not why:
            return True
        waited = now - self._t_created
        bound, name = float(self.settings["start_wait_timeout"]), "start_wait_timeout"
        if bound <= 0.0:
            bound, name = float(self.settings["command_timeout"]), "command_timeout"
        if waited >= bound:
            self._stop(f"{self.timing}: not started, so no command for step 0, within "
                       f"{name} = {bound:g} s "
                       f"({'; '.join(why)}): is the controller running (and every required "
                       "subscriber), on this domain and namespace? Stopping.")
        elif (self._required or self._required_clock) and self._throttled("waiting"):
            self.get_logger().info(f"waiting {waited:.1f} s to start: {'; '.join(why)}")
        return False

    # ---- commands (both timings) ---------------------------------------------------------------
    def _on_command(self, msg: TorqueCommand) -> None:
        if self.stopped:
            return
        if msg.session != self.session:
            self.refused_commands += 1
            if self._throttled("refused"):
                self.get_logger().warning(
                    f"refused a torque command for step {msg.step} with session {msg.session} "
                    f"(this run's: {self.session}): another cell's controller or a stray "
                    f"publisher ({self.refused_commands} refused so far; command publishers "
                    f"{self.command_publishers or '?'})")
            return
        if not self.started:
            return  # no sample sent yet: nothing carries this session
        k = self._sensors.step
        if msg.step > k:  # answers a sample that was never sent
            self.rejected_commands += 1
            if self._throttled("future"):
                self.get_logger().warning(f"command for step {msg.step} while at step {k}: "
                                          f"ignored ({self.rejected_commands} rejected so far)")
            return
        if msg.step < k:
            self._on_stale_command(msg, k)
            return
        if not self._session_seen:
            self._session_seen = True
            self._pair()
        if self.timing == "realtime":
            self._on_realtime_command(msg)
            return
        tau = self._validated_torque(msg)
        self._advance(np.zeros(3) if tau is None else tau)
        # the next sample is out: command_timeout counts from here, not from before the step
        # (a step that compiles a kernel, tens of seconds on a loaded machine, is not the
        # controller's silence)
        self._last_progress = time.monotonic()

    def _on_stale_command(self, msg: TorqueCommand, k: int) -> None:
        """A command for a step already passed: a duplicate answer to a re-sent sample, a late
        answer (realtime) or stale garbage. Counted and logged; realtime holds a late answer's
        torque if it is newer than the held one (it still is no fresh command for step k)."""
        self.stale_commands += 1
        if self._throttled("stale"):
            self.get_logger().warning(
                f"command for step {msg.step} while at step {k}: stale ({self.stale_commands} "
                "stale so far; duplicates of re-sent samples, late answers or stale garbage)")
        if self.timing == "realtime" and self.clock_running:
            self._last_cmd_wall = time.monotonic()  # the controller is alive
            if msg.step > self._tau_step:
                tau = self._validated_torque(msg)
                self._tau = np.zeros(3) if tau is None else tau
                self._tau_step = msg.step

    def _pair(self) -> None:
        """From the first command with this session on: the one publisher on the command topic
        is the paired controller (if several publish, none is; all are reported). rclpy's message
        info names no publisher, so this is the graph's word at that moment; a graph that does
        not show the publisher yet (across processes the first command can come before its
        node's graph information) leaves the pairing to the next graph check."""
        infos = self.get_publishers_info_by_topic(self._sub_cmd.topic_name)
        names = sorted({i.node_namespace.rstrip("/") + "/" + i.node_name for i in infos
                        if _UNKNOWN_NODE not in i.node_name})
        unnamed = (any(_UNKNOWN_NODE in i.node_name for i in infos)
                   and self._unnamed_checks < UNNAMED_CHECKS)
        if not names or unnamed:
            if unnamed:
                self._unnamed_checks += 1
            return
        if len(names) == 1 and len(infos) == 1:
            self._paired = names[0]
            self.get_logger().info(f"paired with {self._paired} (session {self.session})")
        else:
            self._paired = ""
        self.check_command_publishers()

    def check_command_publishers(self) -> list[str]:
        """Graph check (every intruder_check_period [s wall], not per step): the nodes publishing
        on the command topic; every one but the paired controller is an intruder (a warning names
        it once; status and summary list it). Returns the new intruders.

        A writer discovered before its node's graph information shows no name for a moment: it
        gets its verdict once named, or, if it stays nameless for UNNAMED_CHECKS checks, is
        reported as it is (``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``). Such a writer is
        followed by its endpoint gid: once that writer has its name, the placeholder goes (the
        name gets its own verdict: a new intruder, one already listed, or the paired controller
        itself); one that leaves the graph without a name stays listed as it was."""
        if self._paired is None and self._session_seen:
            self._pair()  # calls back here once paired
            return []
        infos = self.get_publishers_info_by_topic(self._sub_cmd.topic_name)
        named = {tuple(i.endpoint_gid) for i in infos if _UNKNOWN_NODE not in i.node_name}
        names = [i.node_namespace.rstrip("/") + "/" + i.node_name for i in infos]
        unnamed = [n for n in names if _UNKNOWN_NODE in n]
        self._unnamed_checks = self._unnamed_checks + 1 if unnamed else 0
        if unnamed and self._unnamed_checks < UNNAMED_CHECKS:
            names = [n for n in names if _UNKNOWN_NODE not in n]
        self.command_publishers = sorted(set(names))
        if self._paired is None:  # before the first command of this session: no verdict yet
            return []
        if self._nameless_reported & named:  # reported nameless writers that now have a name
            self._nameless_reported -= named
            if not self._nameless_reported:
                self.intruders = [n for n in self.intruders if _UNKNOWN_NODE not in n]
        if self._paired:  # anyone else, or a second publisher under the paired name
            suspects = [n for n in self.command_publishers
                        if n != self._paired or names.count(n) > 1]
        else:  # several publishers at the pairing: which one echoes the session is unknown
            suspects = self.command_publishers if len(names) > 1 else []
        if any(_UNKNOWN_NODE in n for n in suspects):
            self._nameless_reported |= {tuple(i.endpoint_gid) for i in infos
                                        if _UNKNOWN_NODE in i.node_name}
        new = [n for n in suspects if n not in self.intruders]
        if new:
            self.intruders += new
            self.get_logger().warning(
                f"{len(infos)} publishers on {self._sub_cmd.topic_name}: {', '.join(names)}; "
                f"intruder(s) {', '.join(new)} (paired with "
                f"{self._paired or 'none: several published at the first command'}); commands "
                "without this run's session are refused")
            self._publish_status(self._sensors, "intruder on the command topic: " + ", ".join(new))
        return new

    # ---- lockstep -----------------------------------------------------------------------------
    def _lockstep_tick(self) -> None:
        if self.stopped:
            return
        now = time.monotonic()
        if not self.started:
            if self._wait_to_start(now):
                self._start()
            return
        idle = now - self._last_progress
        if idle >= float(self.settings["command_timeout"]):
            if self._pub_state.get_subscription_count() == 0:
                why = f"nothing subscribes to {self._pub_state.topic_name}"
            else:
                why = "a subscriber exists but no TorqueCommand with that step arrived"
            self._stop(f"lockstep: no command for step {self._sensors.step} (t = "
                       f"{self._sensors.t:.6f} s) "
                       f"within command_timeout = {self.settings['command_timeout']} s "
                       f"({why}): is the "
                       f"controller running, and does it receive setpoints? Stopping.")
            return
        if idle >= float(self.settings["resend_period"]):
            self.resends += 1
            self._publish_sample(self._sensors)

    # ---- realtime -----------------------------------------------------------------------------
    def _hold_tick(self) -> None:
        """Realtime before the clock runs (every resend_period): wait for the subscribers, then
        hold the start state, re-sending sample 0, until the controller answers it; stop after
        command_timeout without that answer."""
        if self.stopped or self.clock_running:
            return
        now = time.monotonic()
        if self.settings["smoke_test"]:  # the executables contract: a run of its own, at once
            self._start()
            self._start_clock(now, "smoke_test: no start-up wait, no controller needed (the "
                                   "watchdog applies zero torque)")
            return
        if not self.started:
            if self._wait_to_start(now):
                self._start()
            return
        if now - self._last_progress >= float(self.settings["command_timeout"]):
            self._stop(f"realtime: no command for step 0 within command_timeout = "
                       f"{self.settings['command_timeout']} s of holding the start state "
                       f"({self._pub_state.get_subscription_count()} subscriber(s) of "
                       f"{self._pub_state.topic_name}; refused {self.refused_commands}): is the "
                       "controller running, does it echo the session and receive setpoints? "
                       "Stopping.")
            return
        self.resends += 1
        self._publish_sample(self._sensors)

    def _on_realtime_command(self, msg: TorqueCommand) -> None:
        """The answer to the current sample: held from the next step on (fresh). The answer to
        sample 0 starts the clock: the wall schedule's origin is its arrival."""
        now = time.monotonic()
        tau = self._validated_torque(msg)
        self._tau = np.zeros(3) if tau is None else tau
        self._tau_step = msg.step
        self._fresh = True
        self._last_cmd_wall = now
        if not self.clock_running:
            self._start_clock(now, f"step 0 answered after {now - self._last_progress:.3f} s of "
                                   "holding the start state")

    def _start_clock(self, now: float, why: str) -> None:
        """The realtime schedule's origin t0 = now; stepping from here on."""
        self.clock_running = True
        self._t_run = now
        self._last_cmd_wall = now
        self.schedule.start(now)
        self._timer.cancel()
        if not self._driven:  # an executor we do not drive (the one-process cell): a dt timer
            self._step_timer = self.create_timer(self.dt, self._realtime_tick, clock=self._steady)
        self.get_logger().info(f"clock running: {why}")
        self._publish_status(self._sensors, "clock running")

    def spin_once(self, executor) -> None:
        """One turn of the executable's spin loop (``rrr3_common.entry_point.run_node``'s
        ``spin_once``). Lockstep, and realtime until the clock runs: ``executor.spin_once``.
        Realtime with the clock running: the node waits for its commands itself, on a wait set
        holding the command subscription alone, up to the next step's due time, and steps on
        time (rrr3_common.own_loop); the executor gets a non-blocking turn every
        own_loop.SERVICE_PERIOD_S for everything else (parameter services, the graph check).
        That saves the executor's per-callback cost (its
        wait set holds every timer and service, ~0.1 ms a callback here) twice per step
        (docs/nodes.md, "Real time across processes")."""
        self._driven = True
        if self.timing != "realtime" or not self.clock_running or self.stopped:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        loop = self._own_loop
        if loop.serve(executor) and self.stopped:
            return
        wait = self.schedule.due(self._sensors.step) - time.monotonic()
        if wait > 0.0:
            loop.wait(wait)
            loop.take(stop=lambda: self.stopped)
            if time.monotonic() < self.schedule.due(self._sensors.step):
                return
        self._realtime_tick()

    def _realtime_tick(self) -> None:
        """Every due step (catching up, at most MAX_CATCH_UP per call, when the timer was late)."""
        n = 0
        while not self.stopped and n < MAX_CATCH_UP:
            now = time.monotonic()
            if now < self.schedule.due(self._sensors.step):
                return
            self._realtime_step(now)
            n += 1

    def _realtime_step(self, now: float) -> None:
        k = self._sensors.step
        self.schedule.record(k, now)
        last_cmd = self._last_cmd_wall
        assert last_cmd is not None  # set when the clock started (_start_clock)
        silent = now - last_cmd > float(self.settings["watchdog_timeout"])
        if silent:
            if not self.watchdog_tripped:
                self.watchdog_tripped = True
                self.watchdog_trips += 1
                if self.first_watchdog_trip_time is None:
                    self.first_watchdog_trip_time = self._sensors.t
                self.get_logger().error(
                    f"watchdog: no torque command for {now - last_cmd:.3f} s (> "
                    f"watchdog_timeout = {self.settings['watchdog_timeout']} s) at t = "
                    f"{self._sensors.t:.3f} s: zero torque ({self.watchdog_trips} trips so far)")
                self._publish_status(self._sensors, "watchdog tripped: zero torque")
            tau = np.zeros(3)
        else:
            if self.watchdog_tripped:
                self.watchdog_tripped = False
                self.get_logger().info("watchdog: commands are back")
            tau = self._tau
        if not self._fresh:
            self.missed_commands += 1
        self._fresh = False
        self._advance(tau)

    # ---- results ------------------------------------------------------------------------------
    def history(self) -> dict[str, np.ndarray]:
        """Per-step arrays (keep_history=True): t (N,), pose, pose_dot, disturbance (N, 3) at t_k
        before step k, applied_torque (N, 3) held over [t_k, t_k+1], saturated (N,)."""
        return {k: np.array(v) for k, v in self._hist.items()}

    def history_rows(self) -> Mapping[str, Sequence[Any]]:
        """The live per-step lists behind ``history()`` (no copy; read them, never change them):
        a watcher of the run (the cell's divergence stop) reads the new rows after each spin."""
        return self._hist


def _on_exit(node: SimulatorNode, _reason: str) -> None:
    """run_node's on_exit: the run is over (done, stopped, signal); before the node and its
    writers go, wait (bounded, EXIT_ACK_TIMEOUT_S) until every matched reader acknowledged what
    was published, so that a separate recorder gets the last step (a process that exits at once
    takes its unsent or unrepaired samples with it)."""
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
