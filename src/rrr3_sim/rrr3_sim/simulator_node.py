"""The ``simulator`` node: a thin ROS 2 shell around ``rrr3_sim.plant.Plant``.

Publishes (stamped with simulation time t_k = k dt): ``/clock``, ``/actuators/state``
(rrr3_msgs/ActuatorState, step k), ``/platform/state`` (ground truth), ``/disturbance`` (applied),
``/joint_states`` (9 joints: positions, velocities, efforts; decimated), ``/simulator/status``
(decimated, and on every event); standard types for viewers (rrr3_sim.standard_outputs, rates in
simulation time): ``robot_markers`` and ``platform/pose`` (``marker_rate``), ``diagnostics``
(``diagnostics_rate``, and when the run ends).
Subscribes ``/actuators/command`` (rrr3_msgs/TorqueCommand; ``step`` echoes the sample it answers).

Timing (parameter ``timing``, read-only):

* ``lockstep`` (default): step k -> k+1 runs inside the command callback, only when the command
  with ``step == k`` arrived (event-driven). A slow steady-clock timer (``resend_period``) starts the
  run once ``/actuators/state`` has a subscriber, re-sends the current sample if no answer came
  (startup races), and stops the node with a clear error after ``command_timeout`` wall seconds
  without an answer (missing controller).
* ``realtime``: a steady-clock timer at dt steps the plant with the latest command held; deadline
  misses (a step later than one period behind its wall-clock slot) and steps without a fresh
  command are counted; after ``watchdog_timeout`` wall seconds of silence the torque is zero and
  ``watchdog_tripped`` is reported.

Bad commands (NaN, inf, wrong length) are logged (throttled), counted, and zero torque is applied
for that step; the run goes on. Torques beyond the limit are clipped by the plant and reported.
With ``duration`` > 0 [s of simulation] the node reports done (``done``; status message 'done').

Parameters: the robot's (``robot.*``, robot.yaml), the plant's (PlantConfig fields, plant.yaml),
the disturbance (``disturbance.*``: plant.yaml's, the harmonic keys' defaults the paper's from
disturbances.yaml) and the node's own (config/simulator_node.yaml: timing, duration, timeouts,
decimations); every one declared with a descriptor, an unknown override refused.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rosgraph_msgs.msg import Clock as ClockMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray
from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, SimulatorStatus, TorqueCommand

from rrr3_model.params import RobotParams, load_robot_params
from rrr3_model.errors import ModelError
from rrr3_common.entry_point import run_node
from rrr3_common.params import (ParamSpec, ParameterValidator, ROBOT_SPECS, declare_dataclass,
                                declare_parameters, load_node_settings, read_parameters,
                                refuse_undeclared)
from rrr3_common.qos import GRAPH_QOS
from rrr3_common.stamps import decimation, set_stamp, stamp_ns

from .disturbance import named_disturbance
from .errors import PlantConfigError, SimError
from .integrators import INTEGRATORS
from .plant import Plant, PlantConfig, load_plant_config
from .standard_outputs import SimulatorOutputs

__all__ = ["SimulatorNode", "TIMING_MODES", "JOINT_NAMES", "disturbance_parameters", "main"]

TIMING_MODES = ("lockstep", "realtime")
#: Keys of the flat harmonic disturbance parameters (``disturbance.<key>``).
_HARMONIC_KEYS = ("joint", "amplitude", "omega", "phase")

#: Names of the nine joints of /joint_states (order of rrr3_model.kinematics.joint_angles).
JOINT_NAMES = tuple([f"active_joint_{i}" for i in (1, 2, 3)] + [f"passive_joint_{i}" for i in (1, 2, 3)]
                    + [f"platform_joint_{i}" for i in (1, 2, 3)])

_PLANT_SPECS: Dict[str, ParamSpec] = {
    "dt": ParamSpec("simulation step = control period dt [s]", 1e-6, 1.0),
    "substeps": ParamSpec("integrator sub-steps per dt [-]", 1, 1000),
    "integrator": ParamSpec("fixed-step integrator [-]", choices=tuple(sorted(INTEGRATORS))),
    "torque_limit": ParamSpec("actuator torque limit per joint [N m]", 1e-6, 1e6),
    "initial_pose": ParamSpec("initial platform pose (x [m], y [m], phi [rad])", -10.0, 10.0),
    "initial_velocity": ParamSpec("initial platform velocity [m/s, m/s, rad/s]", -100.0, 100.0),
    "singularity_stop_margin": ParamSpec("stop the plant when the smaller normalised singularity "
                                         "margin falls below this [-]", 0.0, 0.999999),
}

_DIST_SPECS: Dict[str, ParamSpec] = {
    "model": ParamSpec("disturbance model on the active joints [-] (harmonic keys below; other "
                       "models through disturbance.spec)",
                       choices=("none", "harmonic", "harmonics", "step", "noise")),
    "joint": ParamSpec("harmonic disturbance: joint number (paper: 1) [-]", 1, 3),
    "amplitude": ParamSpec("harmonic disturbance amplitude [N m] (paper: 20)", -1e4, 1e4),
    "omega": ParamSpec("harmonic disturbance angular frequency [rad/s] (paper: 50)", 0.0, 1e6),
    "phase": ParamSpec("harmonic disturbance phase [rad]", -100.0, 100.0),
    "spec": ParamSpec("full disturbance mapping as YAML flow text, e.g. '{model: step, time: 1.0, "
                      "value: [5, 0, 0]}'; overrides the keys above when not empty [-]"),
}

def disturbance_parameters(cfg: Mapping[str, Any]) -> Dict[str, Any]:
    """The ``disturbance.*`` parameter values (without prefix) for a disturbance config mapping:
    a harmonic one (or none) flat, any other as YAML text in ``spec``. The harmonic keys a mapping
    leaves out take the paper's values (rrr3_sim config/disturbances.yaml ``harmonic``)."""
    paper = named_disturbance("harmonic")
    out = {"model": "none", **{k: paper[k] for k in _HARMONIC_KEYS}, "spec": ""}
    cfg = dict(cfg or {"model": "none"})
    if cfg.get("model") in ("none", "harmonic") and set(cfg) <= set(out):
        for k, v in cfg.items():
            out[k] = type(out[k])(v)
    else:
        out["model"] = str(cfg.get("model", "none"))
        out["spec"] = yaml.safe_dump(cfg, default_flow_style=True).strip()
    return out


def _disturbance_config(values: Mapping[str, Any]) -> Dict[str, Any]:
    if values["spec"]:
        try:
            cfg = yaml.safe_load(values["spec"])
        except yaml.YAMLError as exc:
            raise PlantConfigError(f"disturbance.spec is not YAML: {exc}") from exc
        if not isinstance(cfg, dict):
            raise PlantConfigError(f"disturbance.spec must be a mapping, got {values['spec']!r}")
        return cfg
    if values["model"] == "none":
        return {"model": "none"}
    if values["model"] != "harmonic":
        raise PlantConfigError(f"disturbance.model {values['model']!r} needs disturbance.spec")
    return {"model": "harmonic", **{k: values[k] for k in _HARMONIC_KEYS}}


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
        specs = {**{"robot." + k: v for k, v in ROBOT_SPECS.items()}, **_PLANT_SPECS,
                 **{"disturbance." + k: v for k, v in _DIST_SPECS.items()}, **own.specs}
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
        dist_names = declare_parameters(self, disturbance_parameters(plant0.disturbance), _DIST_SPECS,
                                        prefix="disturbance.")
        sim_names = declare_parameters(self, own.defaults, own.specs)
        self.add_on_set_parameters_callback(self._validator)
        refuse_undeclared(self)

        # -- read once, build the core (package errors are reported at the node boundary: main) --
        pv = read_parameters(self, plant_names, "", self._validator)
        dist = _disturbance_config(read_parameters(self, dist_names, "disturbance.", self._validator))
        self.plant_config = PlantConfig(**pv, disturbance=dist)
        self.settings = read_parameters(self, sim_names, "", self._validator)
        self.plant = Plant(self.plant_config, self.robot)
        self.plant.reset(self.plant_config.initial_pose, self.plant_config.initial_velocity)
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
        self._pub_clock = self.create_publisher(ClockMsg, "/clock", GRAPH_QOS)
        self._pub_state = self.create_publisher(ActuatorState, "/actuators/state", GRAPH_QOS)
        self._pub_platform = self.create_publisher(PlatformState, "/platform/state", GRAPH_QOS)
        self._pub_dist = self.create_publisher(Disturbance, "/disturbance", GRAPH_QOS)
        self._pub_joints = self.create_publisher(JointState, "/joint_states", GRAPH_QOS)
        self._pub_status = self.create_publisher(SimulatorStatus, "/simulator/status", GRAPH_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, "robot_markers", GRAPH_QOS)
        self._pub_pose = self.create_publisher(PoseStamped, "platform/pose", GRAPH_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", GRAPH_QOS)
        self._sub_cmd = self.create_subscription(TorqueCommand, "/actuators/command", self._on_command, GRAPH_QOS)
        self._m_clock, self._m_state, self._m_platform = ClockMsg(), ActuatorState(), PlatformState()
        self._m_dist, self._m_status = Disturbance(), SimulatorStatus()
        self._m_dist.model = self.plant.disturbance.name
        self._m_status.timing = self.timing

        # -- run state ---------------------------------------------------------------------------
        self.done = False
        self.error: Optional[str] = None
        self.started = False
        self.rejected_commands = 0
        self.deadline_misses = 0
        self.missed_commands = 0
        self.resends = 0
        self.watchdog_tripped = False
        self._tau = np.zeros(3)
        self._fresh = False
        self._sensors = self.plant.sensors()
        self._last_result = None
        self._prev_saturated = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._t_created = time.monotonic()
        self._last_progress = self._t_created
        self._last_cmd_wall: Optional[float] = None
        self._keep = keep_history
        self._hist: Dict[str, List[np.ndarray]] = {k: [] for k in
                                                    ("t", "pose", "pose_dot", "disturbance", "applied_torque",
                                                     "saturated")}
        if self.timing == "lockstep":
            self._timer = self.create_timer(float(self.settings["resend_period"]), self._lockstep_tick,
                                            clock=self._steady)
        else:
            self._timer = self.create_timer(self.dt, self._realtime_tick, clock=self._steady)
            self._t_start_wall: Optional[float] = None
        self.get_logger().info(
            f"simulator ready: timing={self.timing}, dt={self.dt} s, duration="
            f"{dur if dur > 0 else 'unlimited'} s, disturbance={self.plant.disturbance.name}, "
            f"start pose {np.round(self.plant.state.pose, 4).tolist()}")

    # ---- publishing ---------------------------------------------------------------------------
    def _stamp_ns(self, k: int) -> int:
        return stamp_ns(k * self.dt)  # t_k = k dt, the rounding every node uses (rrr3_common.stamps)

    def _publish_sample(self, s) -> None:
        """The essential per-step messages: /clock and /actuators/state of sensors ``s``."""
        ns = self._stamp_ns(s.step)
        if s.step % self._dec["clock"] == 0:
            set_stamp(self._m_clock.clock, ns)
            self._pub_clock.publish(self._m_clock)
        m = self._m_state
        set_stamp(m.header.stamp, ns)
        m.step = s.step
        m.position[:] = s.joint_position
        m.velocity[:] = s.joint_velocity
        m.acceleration[:] = s.joint_acceleration
        m.effort[:] = s.joint_effort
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
        m.saturated = bool(self._last_result.saturated) if self._last_result is not None else False
        m.watchdog_tripped = self.watchdog_tripped
        m.singularity_margin = float(min(s.singularity_margins))  # the plant's, at every accepted state
        m.message = message
        self._pub_status.publish(m)

    def _publish_diagnostics(self, s) -> None:
        state = ("stopped" if self.error is not None else "done" if self.done else
                 "running" if self.started else "waiting")
        values = {"deadline_misses": self.deadline_misses, "missed_commands": self.missed_commands,
                  "watchdog_tripped": self.watchdog_tripped, "timing": self.timing,
                  "rejected_commands": self.rejected_commands,
                  "saturated_steps": self.plant.saturated_steps,
                  "singularity_margin": float(min(s.singularity_margins)), "state": state,
                  "error": self.error or ""}
        self._pub_diag.publish(self._views.fill_diagnostics(values, self._stamp_ns(s.step)))

    # ---- stepping -----------------------------------------------------------------------------
    def _validated_torque(self, msg) -> Optional[np.ndarray]:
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
        shown = list(msg.effort)[:6]
        self.get_logger().warning(
            f"rejected torque command for step {msg.step} ({why}: {shown!r}"
            f"{'...' if n != '?' and n > 6 else ''}); zero torque for that step "
            f"({self.rejected_commands} rejected so far)", throttle_duration_sec=1.0)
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
        s = self._sensors
        self._publish_sample(s)
        self._publish_truth(s, force_status=True, message="started")

    def _finish(self) -> None:
        self.done = True
        self._timer.cancel()
        s = self._sensors
        msg = (f"done: {s.step} steps, t = {s.t:.6f} s; rejected commands {self.rejected_commands}, "
               f"saturated steps {self.plant.saturated_steps}, deadline misses {self.deadline_misses}, "
               f"missed commands {self.missed_commands}")
        set_stamp(self._m_clock.clock, self._stamp_ns(s.step))
        self._pub_clock.publish(self._m_clock)
        self._publish_truth(s, force_status=True, message=msg)
        if self._dec_diag and s.step % self._dec_diag:  # else _publish_truth just did
            self._publish_diagnostics(s)
        self.get_logger().info(msg)

    def _stop(self, reason: str) -> None:
        self.error = reason
        self._timer.cancel()
        self.get_logger().error(reason)
        self._publish_status(self._sensors, "stopped: " + reason)
        if self._dec_diag:
            self._publish_diagnostics(self._sensors)

    @property
    def stopped(self) -> bool:
        """True once the run ended (done or error)."""
        return self.done or self.error is not None

    # ---- lockstep -----------------------------------------------------------------------------
    def _on_command(self, msg: TorqueCommand) -> None:
        if self.stopped:
            return
        if self.timing == "realtime":
            tau = self._validated_torque(msg)
            self._tau = np.zeros(3) if tau is None else tau
            self._fresh = True
            self._last_cmd_wall = time.monotonic()
            return
        if not self.started:
            return
        k = self._sensors.step
        if msg.step != k:
            if msg.step > k:  # answers a sample that was never sent
                self.rejected_commands += 1
                self.get_logger().warning(f"command for step {msg.step} while at step {k}: ignored",
                                          throttle_duration_sec=1.0)
            return  # an older step: a duplicate answer to a re-sent sample
        tau = self._validated_torque(msg)
        self._last_progress = time.monotonic()
        self._advance(np.zeros(3) if tau is None else tau)

    def _lockstep_tick(self) -> None:
        if self.stopped:
            return
        now = time.monotonic()
        idle = now - self._last_progress
        if idle >= float(self.settings["command_timeout"]):
            if self._pub_state.get_subscription_count() == 0:
                why = "nothing subscribes to /actuators/state"
            else:
                why = "a subscriber exists but no TorqueCommand with that step arrived"
            self._stop(f"lockstep: no command for step {self._sensors.step} (t = {self._sensors.t:.6f} s) "
                       f"within command_timeout = {self.settings['command_timeout']} s ({why}): is the "
                       f"controller running, and does it receive setpoints? Stopping.")
            return
        if not self.started:
            clock_ok = (not self.settings["start_after_clock_subscriber"]
                        or self._pub_clock.get_subscription_count() > 0)
            if self._pub_state.get_subscription_count() > 0 and clock_ok:
                self._start()
            return
        if idle >= float(self.settings["resend_period"]):
            self.resends += 1
            self._publish_sample(self._sensors)

    # ---- realtime -----------------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        if self.stopped:
            return
        now = time.monotonic()
        if not self.started:
            self._t_start_wall = now
            self._start()
            return
        k = self._sensors.step
        if now - (self._t_start_wall + k * self.dt) > self.dt:
            self.deadline_misses += 1
        last = self._last_cmd_wall if self._last_cmd_wall is not None else self._t_start_wall
        silent = now - last > float(self.settings["watchdog_timeout"])
        if silent:
            if not self.watchdog_tripped:
                self.watchdog_tripped = True
                self.get_logger().error(
                    f"watchdog: no torque command for {now - last:.3f} s (> watchdog_timeout = "
                    f"{self.settings['watchdog_timeout']} s) at t = {self._sensors.t:.3f} s: zero torque")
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
    def history(self) -> Dict[str, np.ndarray]:
        """Per-step arrays (keep_history=True): t (N,), pose, pose_dot, disturbance (N, 3) at t_k
        before step k, applied_torque (N, 3) held over [t_k, t_k+1], saturated (N,)."""
        return {k: np.array(v) for k, v in self._hist.items()}


def main(args: Optional[list] = None) -> int:
    """``ros2 run rrr3_sim simulator [--ros-args ...]``: spin until done (0) or stopped (1); a
    refused start (bad or unknown parameter) exits 2 (rrr3_common.entry_point.run_node)."""
    return run_node(SimulatorNode, "simulator", args, startup_errors=(SimError, ModelError),
                    runtime_errors=(SimError, ModelError), finished=lambda n: n.stopped,
                    exit_code=lambda n: 0 if n.error is None else 1)


if __name__ == "__main__":
    raise SystemExit(main())
