"""The one-process cell as a library: simulator, trajectory and controller nodes (and optionally
the recorder) in ONE process on ONE executor, running a scenario until the simulator is done.

``run_cell(scenario)`` (tests, bench, reproduction, the ``cell`` executable) builds the nodes in
a private ``rclpy.Context`` from the scenario, resolved once (the same
``rrr3_study.scenario.ResolvedScenario`` the ROS-free loop runs; parameter values from
rrr3_bringup.graph_parameters; the divergence stop's criterion and path from the
resolved scenario), then runs the named steps ``build_nodes`` -> ``wait_ready`` -> ``run`` ->
``drain`` -> ``report``, spinning with a bounded loop (``spin_once(timeout_sec)`` under a
wall-clock deadline), and returns a
``CellResult``: the run as a ``closed_loop.Trace`` (from the nodes' in-memory histories: ground
truth from the simulator, commands and estimates from the controller) and its metrics.
The graph nodes are made with ``use_global_arguments=False``: the scenario, not stray
command-line parameters, defines them. ``controller_node`` puts a node of one's own (any rclpy
node that answers the samples with TorqueCommands) in the controller's place; the trace then
has the simulator's side only (the applied torque as the command, the path's own desired
motion, no estimates) and ``controller`` names the node. This module imports no other
executable's module (the ``cell`` executable, rrr3_bringup.cell, and ``report`` import it, not
the other way round).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rrr3_common.params import load_node_settings
from rrr3_control.controller_node import ControllerNode
from rrr3_control.controllers import PluginController
from rrr3_control.registry import is_afc_mode
from rrr3_control.trajectory_node import TrajectoryNode
from rrr3_recording.errors import RecorderError
from rrr3_recording.recorder import RecorderNode
from rrr3_sim.simulator_node import SimulatorNode
from rrr3_study.closed_loop import Trace, compute_metrics
from rrr3_study.metrics import format_metrics_table
from rrr3_study.scenario import ResolvedScenario, Scenario, ScenarioSource, resolve

from .errors import CellError, CellInterrupted
from .graph_parameters import graph_parameter_values
from .graph_trace import DivergenceWatch, trace_from_histories, truncate_trace

__all__ = ["CellResult", "CellGraph", "EXECUTORS", "graph_parameters", "new_graph", "build_nodes",
           "wait_ready", "run", "drain", "report", "run_cell", "format_table"]

#: Executors of the one process (the choices of the cell's ``executor`` parameter, cell.yaml).
EXECUTORS = load_node_settings("rrr3_bringup", "cell").specs["executor"].choices


@dataclass
class CellResult:
    """Outcome of ``run_cell``: trace (closed_loop.Trace over the simulator's steps), metrics (the
    tracking metrics, rrr3_study.metrics), steps, wall_s [s], rtf (simulated / wall time),
    simulator_status (counters), controller (samples, stale_samples, rejected_inputs), bag (path
    or None), controller_history (ControllerNode.history(): per-sample step, mode, torque...)."""

    scenario: Scenario
    trace: Trace
    metrics: dict[str, Any]
    steps: int
    wall_s: float
    rtf: float
    simulator_status: dict[str, Any]
    controller: dict[str, Any]
    bag: str | None = None
    timing: str = "lockstep"
    controller_history: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class CellGraph:
    """The nodes of one run in their private context, and the run's wall-clock budget.

    scenario: the run's resolved scenario; nodes: name -> node ('trajectory', 'controller',
    'recorder' when recording, 'simulator' once ``wait_ready`` made it; on_step callbacks may add
    their own); deadline: time.monotonic() [s] beyond which the run is a CellError; limit [s]: its
    length."""

    scenario: ResolvedScenario
    context: rclpy.Context
    executor: Executor
    params: dict[str, list[Parameter]]
    deadline: float
    limit: float
    nodes: dict[str, Any] = field(default_factory=dict)
    recorder: RecorderNode | None = None
    bag: str | None = None
    #: stop(): a stop request (SIGINT/SIGTERM, rrr3_common.entry_point.StopRequest) ends the run
    stop: Callable[[], bool] = lambda: False
    #: the divergence stop (the scenario's divergence_overrides), fed after every spin
    watch: DivergenceWatch | None = None
    #: nodes['controller'] is a node of one's own (run_cell's controller_node), no ControllerNode
    foreign: bool = False

    @property
    def simulator(self) -> SimulatorNode:
        return self.nodes["simulator"]

    def producers(self) -> list[Any]:
        """The graph nodes whose messages the recorder takes (not the recorder, not probes)."""
        return [self.nodes[n] for n in ("trajectory", "controller", "simulator") if n in self.nodes]


def graph_parameters(scenario: ScenarioSource, timing: str = "lockstep",
                     simulator: Mapping[str, Any] | None = None,
                     controller: Mapping[str, Any] | None = None,
                     trajectory: Mapping[str, Any] | None = None,
                     control_rate_hz: float = 0.0) -> dict[str, list[Parameter]]:
    """``graph_parameters.graph_parameter_values`` as rclpy Parameter overrides, per node."""
    values = graph_parameter_values(scenario, timing, simulator, controller, trajectory,
                                    control_rate_hz=control_rate_hz)
    return {name: [Parameter(k, value=v) for k, v in d.items()] for name, d in values.items()}


def _graph_endpoints(graph: Sequence[Any], topics) -> tuple:
    """(publishers, subscriptions) of the graph nodes on the recorded ``topics``."""
    pubs = [p for n in graph for p in n.publishers if p.topic_name in topics]
    subs = [s for n in graph for s in n.subscriptions if s.topic_name in topics]
    return pubs, subs


def _recorder_ready(g: CellGraph, timeout: float) -> None:
    """Spin until the recorder cannot miss a message of the producers (every recorded topic
    matched both ways, the setpoints sent so far recorded); CellError after ``timeout`` s or the
    deadline."""
    recorder = g.recorder
    assert recorder is not None  # called for recorded runs only
    pubs, subs = _graph_endpoints(g.producers(), recorder.topics)
    published = {"/setpoint": g.nodes["trajectory"].published}
    try:
        recorder.wait_until_ready(g.executor, pubs, subs, published,
                                    timeout=max(0.0, min(timeout, g.deadline - time.monotonic())),
                                    stop=g.stop)
    except RecorderError as exc:
        raise CellError(f"cell: {exc}") from exc


def new_graph(scenario: ResolvedScenario, params: dict[str, list[Parameter]],
              context: rclpy.Context, executor: str, bag: str | None, limit: float
              ) -> CellGraph:
    """An empty graph of one run: a new executor ('events' | 'single_threaded') in ``context``,
    the deadline ``limit`` [s] from now, the divergence watch (the scenario's criterion and
    path), no node yet."""
    if executor == "events":
        from rclpy.experimental import EventsExecutor

        exe: Executor = EventsExecutor(context=context)
    else:
        exe = SingleThreadedExecutor(context=context)
    watch = DivergenceWatch(scenario.divergence, scenario.trajectory)
    return CellGraph(scenario, context, exe, params, time.monotonic() + limit, limit, bag=bag,
                     watch=watch)


def build_nodes(g: CellGraph, overwrite: bool = False,
                controller_node: Callable[..., Node] | None = None) -> None:
    """Step 1: the trajectory, the controller and (``g.bag``: a bag directory) the recorder,
    added to the executor. The recorder comes after the trajectory, so that it subscribes
    /setpoint transient local (rosbag2's QoS adaptation) and gets the start window published
    before it existed. The simulator is not made yet (``wait_ready``). controller_node: the
    controller is ``controller_node(context=g.context)`` instead of a ControllerNode (CellError
    unless that returns an rclpy Node of the graph's context)."""
    common: dict[str, Any] = dict(context=g.context, use_global_arguments=False)
    g.nodes["trajectory"] = TrajectoryNode(parameter_overrides=g.params["trajectory"], **common)
    if controller_node is None:
        g.nodes["controller"] = ControllerNode(keep_history=True,
                                               parameter_overrides=g.params["controller"],
                                               **common)
    else:
        g.nodes["controller"] = _own_controller(controller_node, g.context)
        g.foreign = True
    if g.bag is not None:
        # the simulator's batches (record_batch_steps > 0): the recorder takes them
        batched = any(p.name == "record_batch_steps" and p.value
                      for p in g.params["simulator"])
        g.recorder = g.nodes["recorder"] = RecorderNode(g.bag, overwrite=overwrite,
                                                        batches=batched, **common)
    for node in g.nodes.values():
        g.executor.add_node(node)


def _own_controller(make: Callable[..., Node], context: rclpy.Context) -> Node:
    """``make(context=context)``, checked: an rclpy Node of ``context``."""
    node = make(context=context)
    if not isinstance(node, Node):
        raise CellError(f"cell: controller_node must return an rclpy Node, got "
                        f"{type(node).__name__}")
    if node.context is not context:
        node.destroy_node()
        raise CellError("cell: the controller node must be made in the context it is given "
                        "(Node(..., context=context))")
    return node


def wait_ready(g: CellGraph) -> None:
    """Step 2: the recorder (if any) holds the start window, then the simulator is made (it comes
    last: nothing is stepped before the recorder can take every message of the run) and joins
    the executor once the recorder matched it too."""
    if g.recorder is not None:
        # the start window arrives asynchronously (late-joiner delivery); its writer keeps only
        # the last ceil(lookahead / period) + 8 setpoints, so it must be in before the run moves
        _recorder_ready(g, 10.0)
    if g.stop():
        return
    sim = g.nodes["simulator"] = SimulatorNode(keep_history=True,
                                               parameter_overrides=g.params["simulator"],
                                               context=g.context, use_global_arguments=False)
    if g.recorder is not None:
        # the simulator's command_timeout runs from its creation: stay well inside it
        _recorder_ready(g, 0.5 * float(sim.settings["command_timeout"]))
    g.executor.add_node(sim)


def run(g: CellGraph, on_step: Callable[[dict[str, Any], Executor], None] | None = None
        ) -> float:
    """Step 3: spin until the simulator stops; returns the wall time of the run [s]. CellError
    beyond the deadline or when the simulator stopped with an error; CellInterrupted once
    ``g.stop()`` is true (checked between two spins: a callback always finishes).
    on_step(nodes, executor) after every spin_once. The divergence watch sees every new step
    after each spin; at a diverged step the simulator is halted (the trace ends there in
    ``report``, as the ROS-free loop's does)."""
    if g.stop():
        raise CellInterrupted(f"cell: scenario {g.scenario.name!r} interrupted before its start")
    sim = g.simulator
    t0 = time.perf_counter()
    while not sim.stopped:
        if g.stop():
            raise CellInterrupted(f"cell: scenario {g.scenario.name!r} interrupted at step "
                                  f"{sim.plant.step_index}")
        if time.monotonic() > g.deadline:
            raise CellError(f"cell: scenario {g.scenario.name!r} not done within {g.limit:.0f} s "
                            f"wall (at step {sim.plant.step_index})")
        g.executor.spin_once(timeout_sec=0.05)
        if on_step is not None:
            on_step(g.nodes, g.executor)
        if _diverged(g) and g.watch is not None:
            sim.halt(f"diverged at step {g.watch.stop_step}: {g.watch.reason}")
    wall = time.perf_counter() - t0
    diverged = _diverged(g)  # the last steps too (the simulator may have finished meanwhile)
    if sim.error is not None and not diverged:
        raise CellError(f"cell: the simulator stopped: {sim.error}")
    return wall


def _diverged(g: CellGraph) -> bool:
    """The watch fed with the steps made so far; True once it flagged one."""
    rows = {} if g.foreign else g.nodes["controller"].history_rows()
    return g.watch is not None and bool(g.watch.check(g.simulator.history_rows(), rows))


def drain(g: CellGraph) -> None:
    """Step 4 (recorded runs): every producer's messages acknowledged by their reliable
    subscribers (the recorder among them), everything queued taken (the trajectory answers the
    last /clock meanwhile), then the bag finalised. CellError when a publisher stays
    unacknowledged."""
    if g.recorder is None:
        return
    for node in g.producers():  # partial batches (record_batch_steps, status_batch_samples)
        flush = getattr(node, "flush_batch", None)
        if flush is not None:
            flush()
    pubs, _ = _graph_endpoints(g.producers(), g.recorder.topics)
    for p in pubs:
        left = max(0.1, min(10.0, g.deadline - time.monotonic()))
        if not p.wait_for_all_acked(Duration(seconds=left)):
            raise CellError(f"cell: the messages on {p.topic_name} were not all acknowledged "
                            f"within {left:.1f} s; the bag would miss some")
    try:
        g.recorder.drain(g.executor, timeout=max(1.0, min(10.0, g.deadline - time.monotonic())))
    except RecorderError as exc:
        raise CellError(f"cell: {exc}") from exc
    g.recorder.close()


def report(g: CellGraph, wall: float, timing: str) -> CellResult:
    """Step 5: the run's trace from the nodes' histories (ending at the diverged step when the
    watch flagged one), its metrics (with the scenario's divergence criterion) and counters."""
    sim, ctl = g.simulator, g.nodes["controller"]
    if g.foreign:
        mode = f"node:{ctl.get_fully_qualified_name()}"
        history: dict[str, np.ndarray] = {}
    else:
        mode, history = ctl.controller.mode, ctl.history()
    trace = trace_from_histories(sim.history(), history, g.scenario.trajectory, mode)
    criterion = None
    if g.watch is not None:
        criterion = g.watch.criterion
        if g.watch.stop_step is not None:
            trace = truncate_trace(trace, g.watch.stop_step + 1)
    metrics = compute_metrics(trace, afc=is_afc_mode(trace.mode), criterion=criterion)
    law = None if g.foreign else ctl.controller
    if isinstance(law, PluginController):  # a plug-in law: its boundary's verdict, as ROS-free
        metrics["law_faults"], metrics["law_fault"] = int(law.law_faults), law.first_law_fault
    steps = len(trace.t)
    status = {"rejected_commands": sim.rejected_commands,
              "saturated_steps": sim.plant.saturated_steps,
              "deadline_misses": sim.deadline_misses, "missed_commands": sim.missed_commands,
              "resends": sim.resends, "watchdog_tripped": sim.watchdog_tripped,
              "diverged": bool(metrics["diverged"]),
              "diverged_reason": metrics["diverged_reason"]}
    if g.foreign:
        ctl_info: dict[str, Any] = {"node": ctl.get_fully_qualified_name(), "mode": mode}
    else:
        ctl_info = {"samples": ctl.samples, "stale_samples": ctl.stale_samples,
                    "rejected_inputs": ctl.controller.rejected_inputs,
                    "law_faults": ctl.law_faults, "mode": ctl.controller.mode}
    rtf = steps * sim.dt / wall if wall > 0 else float("inf")
    return CellResult(g.scenario.scenario, trace, metrics, steps, wall, rtf, status, ctl_info,
                      g.bag, timing, history)


def _close(g: CellGraph) -> None:
    """Tear down: executor, every node (a recorder still open is finalised first), context."""
    g.executor.shutdown(timeout_sec=1.0)
    for node in g.nodes.values():
        if isinstance(node, RecorderNode) and not node.closed:
            node.close()
        node.destroy_node()


def run_cell(scenario: ScenarioSource, *, timing: str = "lockstep",
             executor: str = "events", output_dir: str | Path | None = None,
             record: bool = False, overwrite: bool = False,
             wall_timeout: float | None = None,
             simulator_parameters: Mapping[str, Any] | None = None,
             controller_parameters: Mapping[str, Any] | None = None,
             trajectory_parameters: Mapping[str, Any] | None = None,
             on_step: Callable[[dict[str, Any], Executor], None] | None = None,
             context_args: list[str] | None = None,
             stop: Callable[[], bool] | None = None,
             controller_node: Callable[..., Node] | None = None,
             domain_id: int | None = None, control_rate_hz: float = 0.0) -> CellResult:
    """Run ``scenario`` (a ResolvedScenario, or what rrr3_study.scenario.resolve takes: a
    Scenario, a packaged name or a YAML path, resolved once here) through the ROS graph in one
    process.

    timing: 'lockstep' | 'realtime'; executor: 'single_threaded' | 'events' (rclpy.experimental);
    output_dir + record: record a bag into <output_dir>/bag (an existing bag is an error unless
    overwrite); wall_timeout [s]: CellError beyond it (None: 60 s + 30 x duration);
    simulator_, controller_, trajectory_parameters: extra node parameters (decimations,
    setpoint_timeout, lookahead...); on_step(nodes: dict, executor) is called after every
    spin_once (tests: run-time parameter changes, faults); context_args: rclpy.init arguments of
    the private context; stop(): a stop request (rrr3_common.entry_point.StopRequest), polled
    between two spins: the run ends with CellInterrupted (the nodes torn down, an open bag
    finalised); controller_node: a callable (a Node subclass, a lambda) called as
    ``controller_node(context=ctx)`` that returns the controller, an rclpy Node made in ``ctx``,
    in place of the ControllerNode (the module docstring: what the trace then holds); domain_id:
    the private context's DDS domain (None: ROS_DOMAIN_ID's); control_rate_hz: the control rate
    (graph_parameter_values; 0 = the plant rate): in a sampled-data run the trace's controller
    columns are those of the sample steps, NaN (the desired path: the path's own) between them.
    Raises CellError when the run did not finish.
    """
    scenario = resolve(scenario)
    if executor not in EXECUTORS:
        raise CellError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    params = graph_parameters(scenario, timing, simulator_parameters, controller_parameters,
                              trajectory_parameters, control_rate_hz)
    bag = str(Path(output_dir) / "bag") if record and output_dir else None
    limit = wall_timeout if wall_timeout else 60.0 + 30.0 * scenario.duration
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=context_args, domain_id=domain_id)
    g: CellGraph | None = None
    try:
        g = new_graph(scenario, params, ctx, executor, bag, limit)
        if stop is not None:
            g.stop = stop
        build_nodes(g, overwrite, controller_node)
        wait_ready(g)
        wall = run(g, on_step)
        drain(g)
        return report(g, wall, timing)
    finally:
        if g is not None:
            _close(g)
        rclpy.try_shutdown(context=ctx)


def format_table(results: list[CellResult]) -> str:
    """A short results table of cell runs (rrr3_study.metrics.format_metrics_table: RMS/max
    errors, peak torques...), with each run's mode, disturbance and real-time factor."""
    label = {id(r): f"{r.scenario.name or '-'}" for r in results}
    table = {label[id(r)]: r.metrics for r in results}
    extra = {"mode": {label[id(r)]: r.trace.mode for r in results},
             "disturbance": {label[id(r)]: str(r.scenario.disturbance.get("model", "?"))
                             for r in results},
             "RTF": {label[id(r)]: f"{r.rtf:.2f}" for r in results}}
    return format_metrics_table(table, extra)
