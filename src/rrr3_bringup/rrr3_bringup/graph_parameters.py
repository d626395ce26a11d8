"""The graph's parameter values, without ROS: what each node of the cell is given
for a scenario and a timing. One source for the three ways the graph is started, so they cannot
drift: the one-process ``cell`` (rrr3_bringup.cell_run), the separate processes of
``cell_processes`` and the launch file (launch/cell.launch.py).

    values = graph_parameter_values(resolve("demo"), "lockstep")
    values["simulator"]["dt"]        # 0.001 [s], the controller's control period
    process_parameter_values(...)    # the same, with the cross-process start-up guards (+ recorder)

The values come from the scenario's one resolution (rrr3_study.scenario.resolve: a
ResolvedScenario is taken as it is, anything else is resolved here). Semantics (those of the
ROS-free closed loop, rrr3_study.closed_loop): plant dt = control period; the simulator starts at
the scenario's start state (pose AND velocity on the path); the simulator's robot.* are the
plant's robot (plant_robot_overrides, a payload folded into the platform's mass and inertia:
scenario.robot_yaml_overrides), its sensors.* the scenario's sensor_overrides; the controller's
robot.* its own model (controller_model_overrides on the plant's working modes and home pose);
the trajectory's robot.* the plant's (its home pose and working modes). divergence_overrides are
no node parameter: the one-process cell's divergence stop takes the resolved criterion (cell_run).
A control rate (``control_rate_hz`` > 0, a whole divisor of the plant rate 1 / dt: a sampled-data
run, rrr3_sim.control_rate) goes to the simulator, and its period 1 / control_rate_hz is the
controller's control_period and the trajectory's grid period (derived here, so the controller's
discrete parts and the samples it gets cannot disagree); 0 keeps every value as it is.
Values are as ROS takes them: lists not tuples, numbers of a float parameter as floats.
Only core modules are imported here (no rclpy): tests/test_core_purity.py checks it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rrr3_control.registry import split_overrides
from rrr3_model.params import load_robot_params
from rrr3_sim.control_rate import ControlRate
from rrr3_sim.disturbance import disturbance_parameters
from rrr3_sim.errors import ControlRateError
from rrr3_sim.sensor_models import load_sensor_config
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import Scenario, ScenarioSource, resolve, robot_yaml_overrides

__all__ = ["GraphNode", "GRAPH_NODES", "RECORDER_NODE", "CROSS_PROCESS_SIMULATOR",
            "REALTIME_CROSS_PROCESS_CONTROLLER", "REALTIME_CLOCK_RATE_HZ",
            "REALTIME_CROSS_PROCESS_TRAJECTORY", "REALTIME_CROSS_PROCESS_RECORDER",
            "REALTIME_CROSS_PROCESS_SIMULATOR", "marker_parameters",
            "SUPERVISED", "RECORDED_CROSS_PROCESS",
           "disturbance_parameters", "graph_parameter_values", "scenario_changes", "scenario_with",
           "process_parameter_values", "launch_parameter_values", "live_view_parameters"]


@dataclass(frozen=True)
class GraphNode:
    """One node of the cell: its name (also the key of the parameter dicts), the ament package
    and the executable that runs it on its own (``ros2 run <package> <executable>``)."""

    name: str
    package: str
    executable: str


#: The graph's nodes in start order: the simulator last (nothing steps before the others exist).
GRAPH_NODES: tuple[GraphNode, ...] = (GraphNode("trajectory", "rrr3_control", "trajectory"),
                                      GraphNode("controller", "rrr3_control", "controller"),
                                      GraphNode("simulator", "rrr3_sim", "simulator"))
#: The recorder, when a run is recorded (started before the simulator).
RECORDER_NODE = GraphNode("recorder", "rrr3_recording", "recorder")

#: Separate processes only: the simulator must not step before the trajectory hears /clock
#: (ticks sent before discovery completes are lost and the setpoints stall; in real time the run
#: goes on without them). Any /clock subscriber (start_after_clock_subscriber) is not enough: the
#: recorder's can match first, while the simulator's participant has not yet discovered the
#: trajectory's, for a whole 0.5 s realtime run in 17 of 30 (docs/processes.md); so the
#: trajectory by name (required_clock_subscribers), for up to start_wait_timeout (discovery took
#: up to 2.6 s here; the default bound, command_timeout's 5 s, left little to spare). The
#: one-process cell orders its start-up itself.
CROSS_PROCESS_SIMULATOR: Mapping[str, Any] = {"start_after_clock_subscriber": True,
                                              "required_clock_subscribers": ("trajectory",),
                                              "start_wait_timeout": 30.0}
#: Separate processes in real time: a controller short of CPU answers only the newest sample
#: (an older one's answer would be late anyway) and waits on its own wait set rather than the
#: executor (~0.1 ms a callback saved twice a step); it takes its setpoints from the windows only
#: (docs/processes.md, "Setpoints ahead of need").
REALTIME_CROSS_PROCESS_CONTROLLER: Mapping[str, Any] = {"newest_sample_only": True,
                                                        "own_loop": True,
                                                        "setpoint_stream": False}
#: Separate processes in real time: the trajectory waits for /clock on its own wait set and wakes
#: at most every wake_period (5 ms), taking the queued ticks together, and publishes windows of
#: setpoints at 10 Hz reaching 0.3 s ahead instead of the per-setpoint stream, also when recorded
#: (the recorder writes the windows' setpoints into the bag as /setpoint: docs/recording.md,
#: "Batches") (docs/processes.md).
REALTIME_CROSS_PROCESS_TRAJECTORY: Mapping[str, Any] = {"own_loop": True, "stream": False,
                                                        "window_rate_hz": 10.0,
                                                        "window_length": 0.3}
#: Separate processes in real time without a recorder: /clock at this rate [Hz of simulation
#: time] (the simulator's clock_decimation = round(1 / (rate * dt))): the trajectory needs it
#: only for its windows (10 Hz) and its desired-pose view (marker_rate, 30 Hz). A recorder
#: records /clock per step, so with one it stays per step.
REALTIME_CLOCK_RATE_HZ = 50.0
#: Separate processes started by a supervisor (cell_processes, the launch file): it ends the
#: trajectory, the controller and the recorder itself, in order, once the simulator has exited;
#: they do not end by themselves when the simulator's writers go (exit_on_done, the default for a
#: node started by hand).
SUPERVISED: Mapping[str, Any] = {"exit_on_done": False}
#: Separate processes with a recorder: the simulator and the controller hand it their per-step
#: messages in batches of 10 steps (one delivery each per 10 ms at 1 kHz instead of ~8 a step),
#: their live per-step topics but actuators/state going out at a tenth of the rate (the
#: trajectory's 50 ms lookahead covers the 10 ms /clock); the bag is the same (docs/recording.md,
#: "Batches").
RECORDED_CROSS_PROCESS: Mapping[str, Mapping[str, Any]] = {
    "simulator": {"record_batch_steps": 10, "batch_live_decimation": 10},
    "controller": {"status_batch_samples": 10, "status_live_decimation": 10},
    "recorder": {"batches": True},
}
#: Separate processes in real time: the simulator's /robot_markers and /platform/pose off
#: (marker_rate 0). A MarkerArray of the mechanism and its 100-point trail costs about 1 ms of the
#: simulator's one thread (filling and publishing it, 0.5 + 0.7 ms p50 in a traced real-time run),
#: a whole 1 kHz period: at 30 Hz the overrun periods and their catch-up steps were the largest
#: share of the missed commands (docs/processes.md, "Viewer topics in real time"). The marker_rate
#: of cell_processes and of the launch file puts them back; /joint_states and /robot_description
#: still serve RViz (robot_state_publisher).
REALTIME_CROSS_PROCESS_SIMULATOR: Mapping[str, Any] = {"marker_rate": 0.0}
#: Separate processes in real time: the recorder takes its ~7000 messages a second from its own
#: wait set instead of the executor's callbacks (docs/processes.md).
REALTIME_CROSS_PROCESS_RECORDER: Mapping[str, Any] = {"own_loop": True}

def _ros_value(value: Any) -> Any:
    """A parameter value as ROS takes it: tuples as lists, mixed int/float lists as floats."""
    if isinstance(value, tuple):
        value = list(value)
    if (isinstance(value, list) and value
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            and any(isinstance(v, float) for v in value)):
        value = [float(v) for v in value]
    return value


def _floats(mapping: Mapping[str, Any], reference: Mapping[str, Any]) -> dict[str, Any]:
    """Cast numbers to the type of the reference default (ROS parameter types are strict)."""
    out = {}
    for k, v in mapping.items():
        ref = reference.get(k)
        if isinstance(ref, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        elif (isinstance(ref, (list, tuple)) and ref and isinstance(ref[0], float)
              and isinstance(v, (list, tuple))):
            v = [float(x) for x in v]
        out[k] = v
    return out


def graph_parameter_values(scenario: ScenarioSource, timing: str = "lockstep",
                           simulator: Mapping[str, Any] | None = None,
                           controller: Mapping[str, Any] | None = None,
                           trajectory: Mapping[str, Any] | None = None,
                           control_rate_hz: float = 0.0
                           ) -> dict[str, dict[str, Any]]:
    """Parameter values of each graph node for ``scenario`` (a ResolvedScenario, or what
    rrr3_study.scenario.resolve takes): {'simulator': {name: value}, 'trajectory': {...},
    'controller': {...}} (module docstring). timing: 'lockstep' | 'realtime'. simulator,
    controller, trajectory: extra node parameters (e.g. decimations, setpoint_timeout,
    lookahead), applied last. control_rate_hz: the control rate [Hz] (0 = the plant rate;
    ScenarioError when it does not divide the plant rate)."""
    rs = resolve(scenario)
    sampled = _sampled(rs.dt, control_rate_hz)
    sc, cfg = rs.scenario, rs.controller_config
    robot = load_robot_params().to_dict()
    plant_robot_values = _floats(robot_yaml_overrides(rs.plant_robot), robot)
    pose, vel = rs.start_pose, rs.start_velocity
    sim = {"timing": timing, "duration": float(sc.duration), "dt": cfg.control_period,
           "initial_pose": [float(v) for v in pose], "initial_velocity": [float(v) for v in vel]}
    plant = dict(sc.plant_overrides)
    for key in ("dt", "initial_pose", "initial_velocity", "disturbance"):
        plant.pop(key, None)
    sim.update(_floats(plant, {"torque_limit": [1.0], "substeps": 1}))
    sim.update({"disturbance." + k: v
                for k, v in disturbance_parameters(sc.disturbance).items()})
    sim.update({"robot." + k: v for k, v in plant_robot_values.items()})
    sim.update({"sensors." + k: v for k, v in _floats(
        dict(sc.sensor_overrides), load_sensor_config().__dict__).items()})
    sim.update(sampled.get("simulator", {}))
    sim.update(dict(simulator or {}))
    # ControllerConfig fields as they are; a plug-in's own '<mode>.<name>' (those of the run's
    # mode: the node declares only its start mode's) as the scenario's resolution checked them
    config_over, law_over = split_overrides(sc.controller_overrides)
    ctl = {"mode": sc.mode, **_floats(config_over, cfg.__dict__)}
    ctl.update({f"{sc.mode}.{k}": rs.law_params[k] for k in law_over.get(sc.mode, {})})
    ctl.update({"robot." + k: v for k, v in _floats(
        robot_yaml_overrides(rs.controller_robot), robot).items()})
    # the path is centred on the plant's home pose, in the plant's working modes (scenario.py)
    traj = {"period": cfg.control_period,
            **{"robot." + k: v for k, v in plant_robot_values.items()},
            **dict(sc.trajectory_overrides)}
    if "home_pose" in traj:
        traj["home_pose"] = [float(v) for v in traj["home_pose"]]
    ctl.update(sampled.get("controller", {}))
    traj.update(sampled.get("trajectory", {}))
    ctl.update(dict(controller or {}))
    traj.update(dict(trajectory or {}))
    return {name: {k: _ros_value(v) for k, v in d.items()}
            for name, d in (("simulator", sim), ("trajectory", traj), ("controller", ctl))}


def _sampled(dt: float, control_rate_hz: float) -> dict[str, dict[str, Any]]:
    """The values a control rate sets (module docstring): {} at the plant rate (0)."""
    if not control_rate_hz:
        return {}
    try:
        rate = ControlRate(dt, control_rate_hz)
    except ControlRateError as exc:
        raise ScenarioError(str(exc)) from exc
    return {"simulator": {"control_rate_hz": float(control_rate_hz)},
            "controller": {"control_period": rate.period},
            "trajectory": {"period": rate.period}}


def live_view_parameters(p: Mapping[str, Any]) -> dict[str, Any]:
    """The simulator's live-view parameters of a runner's parameters ``p`` (``foxglove_port``,
    ``foxglove_rate_hz``) when the view is on (foxglove_port > 0), else none: with it off the
    simulator's parameters are the launch file's for the same arguments."""
    if not p["foxglove_port"]:
        return {}
    return {k: p[k] for k in ("foxglove_port", "foxglove_rate_hz")}


def marker_parameters(p: Mapping[str, Any]) -> dict[str, Any]:
    """The simulator's ``marker_rate`` of a runner's parameters ``p`` when it is given
    (``marker_rate`` >= 0), else (negative, -1 by default) none: the graph's own, the simulator's
    default, off in real time across processes (``REALTIME_CROSS_PROCESS_SIMULATOR``)."""
    rate = float(p.get("marker_rate", -1.0))
    return {"marker_rate": rate} if rate >= 0 else {}


def scenario_changes(mode: str = "", disturbance: str = "",
                     duration: float | None = None) -> dict[str, Any]:
    """The scenario keys of the arguments the executables and the launch file take ('' / None =
    the scenario's own): controller mode, named disturbance (rrr3_sim disturbances.yaml),
    duration [s] (> 0); e.g. ``resolve(name, **scenario_changes(mode, '', 2.0))``."""
    changes: dict[str, Any] = {}
    if mode:
        changes["mode"] = mode
    if disturbance:
        changes["disturbance"] = disturbance
    if duration is not None:
        changes["duration"] = duration
    return changes


def scenario_with(scenario: Scenario, mode: str = "", disturbance: str = "",
                  duration: float | None = None) -> Scenario:
    """``scenario`` with ``scenario_changes(mode, disturbance, duration)``. ScenarioError on a
    bad one."""
    changes = scenario_changes(mode, disturbance, duration)
    return scenario.replace(**changes) if changes else scenario


def process_parameter_values(scenario: ScenarioSource, timing: str = "lockstep", *,
                             bag: str = "", overwrite: bool = False, summary_path: str = "",
                             simulator: Mapping[str, Any] | None = None,
                             control_rate_hz: float = 0.0
                             ) -> dict[str, dict[str, Any]]:
    """``graph_parameter_values`` for the graph as separate processes (cell_processes, the
    launch file): the trajectory, the controller and the recorder get ``SUPERVISED``, the
    simulator ``CROSS_PROCESS_SIMULATOR``, in real time the
    controller ``REALTIME_CROSS_PROCESS_CONTROLLER`` and the trajectory
    ``REALTIME_CROSS_PROCESS_TRAJECTORY`` (and, when there is a recorder, the recorder
    ``REALTIME_CROSS_PROCESS_RECORDER``;
    without one the simulator's /clock at ``REALTIME_CLOCK_RATE_HZ``); with ``bag`` (a bag
    directory) a 'recorder' entry (output_dir = bag, overwrite), the simulator's
    ``required_subscribers`` ['recorder'] (nothing is stepped before the recorder has
    subscribed every topic) and ``RECORDED_CROSS_PROCESS`` (batches); with ``summary_path`` the
    simulator's ``summary_path`` (its final counters as JSON); control_rate_hz: as
    ``graph_parameter_values``'s."""
    realtime = timing == "realtime"
    rs = resolve(scenario)  # once: graph_parameter_values takes it as it is
    sim = dict(CROSS_PROCESS_SIMULATOR)
    if bag:
        sim["required_subscribers"] = [RECORDER_NODE.name]
        sim.update(RECORDED_CROSS_PROCESS["simulator"])
    elif realtime:
        period = rs.controller_config.control_period
        sim["clock_decimation"] = max(1, round(1.0 / (REALTIME_CLOCK_RATE_HZ * period)))
    if realtime:
        sim.update(REALTIME_CROSS_PROCESS_SIMULATOR)
    if summary_path:
        sim["summary_path"] = summary_path
    sim.update(dict(simulator or {}))
    ctl = {**SUPERVISED, **(REALTIME_CROSS_PROCESS_CONTROLLER if realtime else {}),
           **(RECORDED_CROSS_PROCESS["controller"] if bag else {})}
    traj = {**SUPERVISED, **(REALTIME_CROSS_PROCESS_TRAJECTORY if realtime else {})}
    values = graph_parameter_values(rs, timing, simulator=sim, controller=ctl, trajectory=traj,
                                    control_rate_hz=control_rate_hz)
    if bag:
        values[RECORDER_NODE.name] = {"output_dir": bag, "overwrite": bool(overwrite),
                                      **SUPERVISED, **RECORDED_CROSS_PROCESS["recorder"],
                                      **(REALTIME_CROSS_PROCESS_RECORDER if realtime else {})}
    return values


def _flag(text: str, what: str) -> bool:
    if text.strip().lower() in ("true", "1", "yes"):
        return True
    if text.strip().lower() in ("false", "0", "no", ""):
        return False
    raise ScenarioError(f"launch: {what} must be true or false, got {text!r}")


def launch_parameter_values(scenario: str = "demo", mode: str = "", disturbance: str = "",
                            duration: str = "", timing: str = "lockstep", bag: str = "",
                            overwrite: str = "false", summary_path: str = "",
                            control_rate_hz: str = "", marker_rate: str = ""
                            ) -> dict[str, dict[str, Any]]:
    """``process_parameter_values`` from the launch arguments of launch/cell.launch.py (strings
    as launch gives them; '' = the scenario's value): scenario name or YAML path, controller
    mode, named disturbance, duration [s], timing, bag directory ('' = no recorder), overwrite
    (true | false: an existing bag), summary_path (the simulator's final counters, '' = none),
    control_rate_hz [Hz] ('' or 0 = the plant rate), marker_rate [Hz] (the simulator's; '' = the
    graph's own, ``marker_parameters``). ScenarioError on a bad one."""
    seconds = None
    if duration:
        try:
            seconds = float(duration)
        except ValueError:
            raise ScenarioError("launch: duration must be a number of seconds, got "
                                f"{duration!r}") from None
    try:
        rate = float(control_rate_hz) if control_rate_hz else 0.0
    except ValueError:
        raise ScenarioError("launch: control_rate_hz must be a number of Hz, got "
                            f"{control_rate_hz!r}") from None
    try:
        markers = marker_parameters({"marker_rate": float(marker_rate) if marker_rate else -1.0})
    except ValueError:
        raise ScenarioError("launch: marker_rate must be a number of Hz, got "
                            f"{marker_rate!r}") from None
    rs = resolve(scenario, **scenario_changes(mode, disturbance, seconds))
    return process_parameter_values(rs, timing, bag=bag, overwrite=_flag(overwrite, "overwrite"),
                                    summary_path=summary_path, simulator=markers,
                                    control_rate_hz=rate)
