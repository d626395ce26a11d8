"""The one-process cell: simulator, trajectory and controller nodes (and optionally the recorder) in
ONE process on ONE executor, running a scenario until the simulator reports done.

    ros2 run rrr3_bringup cell --ros-args -p scenario:=demo -p output_dir:=results/demo

``run_cell(scenario)`` is the library form (tests, bench, reproduction): it builds the nodes in a
private ``rclpy.Context`` from the scenario (the same ``closed_loop.Scenario`` the ROS-free loop
runs), spins with a bounded loop (``spin_once(timeout_sec)`` under a wall-clock deadline), and
returns a ``CellResult``: the run as a ``closed_loop.Trace`` (from the nodes' in-memory histories:
ground truth from the simulator, commands and estimates from the controller) and its metrics.
The graph nodes are made with ``use_global_arguments=False``: the scenario, not stray command-line
parameters, defines them; the cell's own parameters are below (``CELL_SPECS``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from rrr3_control.controller_node import ControllerNode
from rrr3_control.trajectory_node import TrajectoryNode
from rrr3_control.controllers import load_controller_config
from rrr3_control.errors import ControlError
from rrr3_model.errors import ModelError
from rrr3_model.params import load_robot_params
from rrr3_sim.errors import SimError
from rrr3_sim.simulator_node import SimulatorNode, disturbance_parameters

from .closed_loop import Trace, compute_metrics
from .errors import BringupError, CellError, ScenarioError
from .graph_trace import trace_from_histories
from .metrics import format_metrics_table
from rrr3_common.entry_point import EXIT_REFUSED
from rrr3_common.errors import CommonError
from rrr3_common.params import (ParamSpec, ParameterValidator, declare_parameters, load_node_settings,
                                read_parameters, refuse_undeclared)
from .scenario import Scenario, make_scenario, resolve_scenario, scenario_trajectory, start_state

__all__ = ["CellResult", "EXECUTORS", "CELL_SETTINGS", "CELL_SPECS", "graph_parameter_values", "launch_parameter_values",
           "graph_parameters", "run_cell", "format_table", "main"]

#: The cell executable's own parameters: defaults and descriptors (config/cell.yaml).
CELL_SETTINGS = load_node_settings("rrr3_bringup", "cell")
CELL_SPECS: Mapping[str, ParamSpec] = CELL_SETTINGS.specs
#: Executors of the one process (the choices of the ``executor`` parameter).
EXECUTORS = CELL_SPECS["executor"].choices


@dataclass
class CellResult:
    """Outcome of ``run_cell``: trace (closed_loop.Trace over the simulator's steps), metrics (issue
    5 metrics), steps, wall_s [s], rtf (simulated / wall time), simulator_status (counters),
    controller (samples, stale_samples, rejected_inputs), bag (path or None), controller_history
    (ControllerNode.history(): per-sample step, mode, torque...)."""

    scenario: Scenario
    trace: Trace
    metrics: Dict[str, Any]
    steps: int
    wall_s: float
    rtf: float
    simulator_status: Dict[str, Any]
    controller: Dict[str, Any]
    bag: Optional[str] = None
    timing: str = "lockstep"
    controller_history: Dict[str, np.ndarray] = field(default_factory=dict)


def _ros_value(value: Any) -> Any:
    """A parameter value as ROS takes it: tuples as lists, mixed int/float lists as floats."""
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in value) and any(isinstance(v, float) for v in value):
        value = [float(v) for v in value]
    return value


def _floats(mapping: Mapping[str, Any], reference: Mapping[str, Any]) -> Dict[str, Any]:
    """Cast numbers to the type of the reference default (ROS parameter types are strict)."""
    out = {}
    for k, v in mapping.items():
        ref = reference.get(k)
        if isinstance(ref, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        elif isinstance(ref, (list, tuple)) and ref and isinstance(ref[0], float) and isinstance(v, (list, tuple)):
            v = [float(x) for x in v]
        out[k] = v
    return out


def graph_parameter_values(scenario: Scenario, timing: str = "lockstep",
                           simulator: Optional[Mapping[str, Any]] = None,
                           controller: Optional[Mapping[str, Any]] = None,
                           trajectory: Optional[Mapping[str, Any]] = None) -> Dict[str, Dict[str, Any]]:
    """Parameter values of each graph node for ``scenario`` (the closed loop's semantics: plant dt
    = control period, start at the scenario's start state (scenario.start_state: pose and
    velocity), the controller's own model may differ): {'simulator': {name: value}, 'trajectory':
    {...}, 'controller': {...}}, values as ROS takes them. The one-process cell and the
    three-process launch file (launch/cell.launch.py) both use it, so the two graphs run the same.

    simulator, controller, trajectory: extra node parameters (e.g. decimations, setpoint_timeout,
    lookahead), applied last.
    """
    cfg = load_controller_config(overrides=scenario.controller_overrides)
    robot = load_robot_params().to_dict()
    pose, vel = start_state(scenario)
    sim = {"timing": timing, "duration": float(scenario.duration), "dt": cfg.control_period,
           "initial_pose": [float(v) for v in pose], "initial_velocity": [float(v) for v in vel]}
    plant = dict(scenario.plant_overrides)
    for key in ("dt", "initial_pose", "initial_velocity", "disturbance"):
        plant.pop(key, None)
    sim.update(_floats(plant, {"torque_limit": [1.0], "substeps": 1}))
    sim.update({"disturbance." + k: v for k, v in disturbance_parameters(scenario.disturbance).items()})
    sim.update(dict(simulator or {}))
    ctl = {"mode": scenario.mode, **_floats(dict(scenario.controller_overrides), cfg.__dict__)}
    ctl.update({"robot." + k: v for k, v in _floats(dict(scenario.controller_model_overrides), robot).items()})
    traj = {"period": cfg.control_period, **dict(scenario.trajectory_overrides)}
    if "home_pose" in traj:
        traj["home_pose"] = [float(v) for v in traj["home_pose"]]
    ctl.update(dict(controller or {}))
    traj.update(dict(trajectory or {}))
    return {name: {k: _ros_value(v) for k, v in d.items()}
            for name, d in (("simulator", sim), ("trajectory", traj), ("controller", ctl))}


def launch_parameter_values(scenario: str = "demo", mode: str = "", disturbance: str = "", duration: str = "",
                            timing: str = "lockstep") -> Dict[str, Dict[str, Any]]:
    """``graph_parameter_values`` from the launch arguments of launch/cell.launch.py (strings as
    launch gives them; '' = the scenario's value): scenario name or YAML path, controller mode,
    named disturbance (rrr3_sim disturbances.yaml), duration [s], timing. ScenarioError on a bad one."""
    sc = resolve_scenario(scenario)
    overrides: Dict[str, Any] = {}
    if mode:
        overrides["mode"] = mode
    if disturbance:
        overrides["disturbance"] = disturbance
    if duration:
        try:
            overrides["duration"] = float(duration)
        except ValueError:
            raise ScenarioError(f"launch: duration must be a number of seconds, got {duration!r}") from None
    if overrides:
        sc = make_scenario(**{**{f: getattr(sc, f) for f in sc.__dataclass_fields__}, **overrides})
    # Separate processes: the simulator must not step before the trajectory hears /clock (ticks sent
    # before discovery completes are lost and the setpoints stall); the cell orders start-up itself.
    return graph_parameter_values(sc, timing, simulator={"start_after_clock_subscriber": True})


def graph_parameters(scenario: Scenario, timing: str = "lockstep",
                     simulator: Optional[Mapping[str, Any]] = None,
                     controller: Optional[Mapping[str, Any]] = None,
                     trajectory: Optional[Mapping[str, Any]] = None) -> Dict[str, List[Parameter]]:
    """``graph_parameter_values`` as rclpy Parameter overrides, per node."""
    values = graph_parameter_values(scenario, timing, simulator, controller, trajectory)
    return {name: [Parameter(k, value=v) for k, v in d.items()] for name, d in values.items()}


def _graph_endpoints(graph: List[Any], topics) -> tuple:
    """(publishers, subscriptions) of the graph nodes on the recorded ``topics``."""
    pubs = [p for n in graph for p in n.publishers if p.topic_name in topics]
    subs = [s for n in graph for s in n.subscriptions if s.topic_name in topics]
    return pubs, subs


def _recorder_ready(recorder, exe, graph: List[Any], published: Mapping[str, int], deadline: float,
                    timeout: float) -> None:
    """Spin until the recorder cannot miss a message of ``graph`` (every recorded topic matched both
    ways, the ``published`` counts (topic -> messages sent so far) recorded); CellError after
    ``timeout`` s or the deadline."""
    from .errors import RecorderError

    pubs, subs = _graph_endpoints(graph, recorder.topics)
    try:
        recorder.wait_until_ready(exe, pubs, subs, published,
                                  timeout=max(0.0, min(timeout, deadline - time.monotonic())))
    except RecorderError as exc:
        raise CellError(f"cell: {exc}") from exc


def _recorder_finish(recorder, exe, graph: List[Any], deadline: float) -> None:
    """End of a recorded run: every graph publisher's messages acknowledged by their reliable
    subscribers (the recorder among them), everything queued taken (the trajectory answers the
    last /clock meanwhile), then the bag finalised. CellError when a publisher stays unacknowledged."""
    from rclpy.duration import Duration

    from .errors import RecorderError

    pubs, _ = _graph_endpoints(graph, recorder.topics)
    for p in pubs:
        left = max(0.1, min(10.0, deadline - time.monotonic()))
        if not p.wait_for_all_acked(Duration(seconds=left)):
            raise CellError(f"cell: the messages on {p.topic_name} were not all acknowledged within {left:.1f} s; "
                            "the bag would miss some")
    try:
        recorder.drain(exe, timeout=max(1.0, min(10.0, deadline - time.monotonic())))
    except RecorderError as exc:
        raise CellError(f"cell: {exc}") from exc
    recorder.close()


def run_cell(scenario: Union[Scenario, str, Path], *, timing: str = "lockstep", executor: str = "events",
             output_dir: Optional[Union[str, Path]] = None, record: bool = False, overwrite: bool = False,
             wall_timeout: Optional[float] = None, simulator_parameters: Optional[Mapping[str, Any]] = None,
             controller_parameters: Optional[Mapping[str, Any]] = None,
             trajectory_parameters: Optional[Mapping[str, Any]] = None, on_step=None, context_args: Optional[List[str]] = None) -> CellResult:
    """Run ``scenario`` (a Scenario, a packaged name or a YAML path) through the ROS graph in one process.

    timing: 'lockstep' | 'realtime'; executor: 'single_threaded' | 'events' (rclpy.experimental);
    output_dir + record: record a bag into <output_dir>/bag with rrr3_bringup.recorder (imported
    only then; an existing bag is an error unless overwrite); wall_timeout [s]: CellError beyond it; simulator_, controller_, trajectory_parameters:
    extra node parameters (decimations, setpoint_timeout, lookahead...); on_step(nodes: dict, executor) is called after every spin_once
    (tests: run-time parameter changes, faults). Raises CellError when the run did not finish.
    """
    if not isinstance(scenario, Scenario):
        scenario = resolve_scenario(scenario)
    if executor not in EXECUTORS:
        raise CellError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    params = graph_parameters(scenario, timing, simulator_parameters, controller_parameters, trajectory_parameters)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=context_args)
    nodes: Dict[str, Any] = {}
    exe = None
    bag = None
    try:
        common = dict(context=ctx, use_global_arguments=False)
        limit = wall_timeout if wall_timeout else 60.0 + 30.0 * scenario.duration
        deadline = time.monotonic() + limit
        # The simulator comes last and joins the executor last: nothing is stepped (nothing is
        # published but the trajectory's transient-local start window) before the recorder, when
        # there is one, can take every message of the run.
        nodes["trajectory"] = TrajectoryNode(parameter_overrides=params["trajectory"], **common)
        nodes["controller"] = ControllerNode(keep_history=True, parameter_overrides=params["controller"], **common)
        recorder = None
        if record and output_dir:
            from .recorder import RecorderNode  # only when recording is asked for

            bag = str(Path(output_dir) / "bag")
            # after the trajectory node, so that it subscribes /setpoint transient local (rosbag2's
            # QoS adaptation) and gets the start window published before it existed
            recorder = nodes["recorder"] = RecorderNode(bag, overwrite=overwrite, context=ctx,
                                                        use_global_arguments=False)
        if executor == "events":
            from rclpy.experimental import EventsExecutor

            exe = EventsExecutor(context=ctx)
        else:
            exe = SingleThreadedExecutor(context=ctx)
        for node in nodes.values():
            exe.add_node(node)
        if recorder is not None:
            # the start window arrives asynchronously (late-joiner delivery); its writer keeps only
            # the last ceil(lookahead / period) + 8 setpoints, so it must be in before the run moves
            _recorder_ready(recorder, exe, [nodes["trajectory"], nodes["controller"]],
                            {"/setpoint": nodes["trajectory"].published}, deadline, 10.0)
        sim = nodes["simulator"] = SimulatorNode(keep_history=True, parameter_overrides=params["simulator"],
                                                 **common)
        if recorder is not None:
            # the simulator's command_timeout runs from its creation: stay well inside it
            _recorder_ready(recorder, exe, [nodes["trajectory"], nodes["controller"], sim],
                            {"/setpoint": nodes["trajectory"].published}, deadline,
                            0.5 * float(sim.settings["command_timeout"]))
        exe.add_node(sim)
        t0 = time.perf_counter()
        while not sim.stopped:
            if time.monotonic() > deadline:
                raise CellError(f"cell: scenario {scenario.name!r} not done within {limit:.0f} s wall "
                                f"(at step {sim.plant.step_index})")
            exe.spin_once(timeout_sec=0.05)
            if on_step is not None:
                on_step(nodes, exe)
        wall = time.perf_counter() - t0
        if sim.error is not None:
            raise CellError(f"cell: the simulator stopped: {sim.error}")
        if recorder is not None:
            _recorder_finish(recorder, exe, [nodes["trajectory"], nodes["controller"], sim], deadline)
        ctl = nodes["controller"]
        trace = trace_from_histories(sim.history(), ctl.history(), scenario_trajectory(scenario),
                                     ctl.controller.mode)
        metrics = compute_metrics(trace, afc=trace.mode.endswith("_afc"))
        steps = len(trace.t)
        status = {"rejected_commands": sim.rejected_commands, "saturated_steps": sim.plant.saturated_steps,
                  "deadline_misses": sim.deadline_misses, "missed_commands": sim.missed_commands,
                  "resends": sim.resends, "watchdog_tripped": sim.watchdog_tripped}
        ctl_info = {"samples": ctl.samples, "stale_samples": ctl.stale_samples,
                    "rejected_inputs": ctl.controller.rejected_inputs, "mode": ctl.controller.mode}
        return CellResult(scenario, trace, metrics, steps, wall, steps * sim.dt / wall if wall > 0 else float("inf"),
                          status, ctl_info, bag, timing, ctl.history())
    finally:
        if exe is not None:
            exe.shutdown(timeout_sec=1.0)
        for node in nodes.values():
            if node.__class__.__name__ == "RecorderNode" and not getattr(node, "closed", True):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def format_table(results: List[CellResult]) -> str:
    """A short results table of cell runs (rrr3_bringup.metrics.format_metrics_table: RMS/max
    errors, peak torques...), with each run's mode, disturbance and real-time factor."""
    label = {id(r): f"{r.scenario.name or '-'}" for r in results}
    table = {label[id(r)]: r.metrics for r in results}
    extra = {"mode": {label[id(r)]: r.trace.mode for r in results},
             "disturbance": {label[id(r)]: str(r.scenario.disturbance.get("model", "?")) for r in results},
             "RTF": {label[id(r)]: f"{r.rtf:.2f}" for r in results}}
    return format_metrics_table(table, extra)


def _summary(r: CellResult) -> Dict[str, Any]:
    return {"scenario": r.scenario.name, "mode": r.trace.mode, "disturbance": dict(r.scenario.disturbance),
            "duration_s": r.scenario.duration, "timing": r.timing, "steps": r.steps, "wall_s": r.wall_s,
            "rtf": r.rtf, "metrics": r.metrics, "simulator": r.simulator_status, "controller": r.controller,
            "bag": r.bag}


def main(args: Optional[list] = None) -> int:
    """``ros2 run rrr3_bringup cell --ros-args -p scenario:=demo -p output_dir:=results/demo``.

    Exit code 0 when the scenario ran (and SIGINT), 2 for a bad or unknown parameter, 1 when the
    run failed."""
    args = sys.argv if args is None else args
    rclpy.init(args=args)
    logger = rclpy.logging.get_logger("cell")
    node = None
    try:
        node = rclpy.create_node("cell")
        logger = node.get_logger()
        try:
            names = declare_parameters(node, CELL_SETTINGS.defaults, CELL_SPECS)
            validator = ParameterValidator(CELL_SPECS)
            node.add_on_set_parameters_callback(validator)
            refuse_undeclared(node)
            p = read_parameters(node, names, validator=validator)  # bounds and choices, as on set
        except (CommonError, ValueError, rclpy.exceptions.ParameterException) as exc:
            logger.error(f"cell: refused to start: {exc}")
            return EXIT_REFUSED
        scenario = resolve_scenario(p["scenario"])
        overrides = {}
        if p["mode"]:
            overrides["mode"] = p["mode"]
        if p["duration"] > 0:
            overrides["duration"] = p["duration"]
        if p["smoke_test"]:
            overrides["duration"] = 0.02
        if overrides:
            scenario = make_scenario(**{**{f: getattr(scenario, f) for f in scenario.__dataclass_fields__},
                                        **overrides})
        out = Path(p["output_dir"]) if p["output_dir"] and not p["smoke_test"] else None
        logger.info(f"running scenario {scenario.name!r}: mode {scenario.mode}, disturbance "
                    f"{scenario.disturbance.get('model')}, {scenario.duration} s, timing {p['timing']}, "
                    f"executor {p['executor']}" + (f", output {out}" if out else ""))
        logger.info("ready")
        result = run_cell(scenario, timing=p["timing"], executor=p["executor"], output_dir=out,
                          record=bool(p["record"]) and out is not None, overwrite=bool(p["overwrite"]),
                          wall_timeout=p["wall_timeout"] or None)
        print(format_table([result]), flush=True)
        print(f"{result.steps} steps in {result.wall_s:.2f} s wall (real-time factor {result.rtf:.2f}); "
              f"simulator {result.simulator_status}; controller {result.controller}", flush=True)
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "cell_summary.json").write_text(json.dumps(_summary(result), indent=2))
            logger.info(f"summary written to {out / 'cell_summary.json'}")
            if result.bag and p["report"]:
                from .report import report_run  # the bag's own analysis (issue 5)

                report_run(result.bag, out, label=scenario.name,
                           animation="gif" if p["animation"] else "")
                logger.info(f"report (metrics.json, figures) of {result.bag} written to {out}")
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except (BringupError, ControlError, SimError, ModelError, ValueError,
            rclpy.exceptions.ParameterException) as exc:
        logger.error(f"cell: {exc}")
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
