"""One's own controller on the cell, in one process: ``run_cell_in_process``.

The run is the one-process cell of rrr3_bringup (``rrr3_bringup.cell_run.run_cell``): the
simulator, the trajectory and the controller as rclpy nodes on one executor, in a private
``rclpy.Context`` made for the run and shut down after it, in lockstep (the simulator waits for
the answer to each sample: the result does not depend on the machine's load). The controller is

* a mode (``mode='rac'``, or the name of a plug-in law registered in the entry-point group
  ``rrr3_control.controllers``): the cell's own controller node runs it;
* or a node of one's own (``controller_node``): a callable, called as
  ``controller_node(context=ctx)``, that returns an rclpy Node made in ``ctx`` (a Node subclass
  whose ``__init__`` passes ``**kwargs`` on to ``Node.__init__``, or a lambda). It answers every
  ``actuators/state`` sample with a ``rrr3_msgs/TorqueCommand`` on ``actuators/command`` that
  echoes the sample's header stamp, ``step`` and ``session`` (docs/extending.md, the command
  protocol).

The context takes a DDS domain of this process's own (``private_domain``): a run sees no other
graph on the machine, whatever ``ROS_DOMAIN_ID`` says, and no other graph sees it. Every wait is
bounded: the run is a ``CellError`` beyond ``wall_timeout`` (default 60 s + 30 x duration),
and the simulator stops with an error after ``command_timeout`` (simulator parameter, 5 s wall)
without an answer. The compiled kernels of a mode are loaded (after a build: compiled, up to a
minute) before the first run of that mode in the process, outside its wall-clock bound.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node

from rrr3_bringup import cell_run
from rrr3_bringup.errors import CellError
from rrr3_bringup.isolation import isolate
from rrr3_study.closed_loop import Trace, run_closed_loop
from rrr3_study.scenario import ResolvedScenario, ScenarioSource, resolve

__all__ = ["CellResult", "CellError", "private_domain", "run_cell_in_process"]

#: The domain of this process's runs, once taken (``private_domain``).
_DOMAIN: list[int] = []
#: The modes whose kernels this process has loaded (``_load_kernels``).
_LOADED: set[str] = set()


def private_domain() -> int:
    """The DDS domain id of this process's in-process cells: taken on the first call with
    ``rrr3_bringup.isolation.isolate`` on an empty environment (a free domain in 101..232, locked
    with ``flock`` on /tmp/rrr3_dds_domain_<id>.lock for the life of the process, never one
    another live process holds, whatever ROS_DOMAIN_ID says), the same on every later call.
    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in the environment unless it is set.
    IsolationError when every domain is taken."""
    if not _DOMAIN:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        _DOMAIN.append(isolate(environ={}).domain_id)
    return _DOMAIN[0]


def _load_kernels(rs: ResolvedScenario) -> None:
    """The compiled kernels of the run's plant and law in memory before the run's wall clock
    starts: five steps of the same scenario through the ROS-free loop on the reference engine
    (the classes the nodes run, calling the same kernels), once per mode and process."""
    if rs.scenario.mode not in _LOADED:
        run_closed_loop(resolve(rs, duration=5 * rs.dt), engine="reference")
        _LOADED.add(rs.scenario.mode)


@dataclass(frozen=True)
class CellResult:
    """What a run hands back.

    trace: the run as an ``rrr3_study.closed_loop.Trace``, one row per simulator step: t,
    desired_pose / desired_velocity, actual_pose / actual_velocity (ground truth), torque (the
    command), applied_torque, disturbance, saturated, and the controller's estimates. With a
    node of one's own the controller's side is not known to the cell: the torque is the applied
    one, the desired motion the path's own at t_k, the estimates NaN.
    metrics: the tracking metrics (``rrr3_study.metrics``): rms_pos_err_m, max_pos_err_m,
    rms_phi_err_rad, peak_torque_nm, rms_torque_nm, saturated_steps, diverged, ... (plug-in laws:
    law_faults, law_fault).
    summary: scenario, mode ('node:/<name>' for a node of one's own), timing, steps,
    sim_time_s, wall_s, rtf, domain_id, simulator (its counters: rejected_commands,
    missed_commands, resends, deadline_misses, watchdog_tripped, ...), controller (the controller
    node's counters, or the node's name).
    cell: the full ``rrr3_bringup.cell_run.CellResult`` (controller_history, the Scenario...).
    """

    trace: Trace
    metrics: dict[str, Any]
    summary: dict[str, Any]
    cell: cell_run.CellResult

    def describe(self) -> str:
        """One line for an assertion message: mode, steps, errors, the simulator's counters."""
        m, s = self.metrics, self.summary
        sim = s["simulator"]
        return (f"{s['mode']}: {s['steps']} steps ({s['sim_time_s']:.3f} s) in {s['wall_s']:.2f} "
                f"s wall, rms_pos_err {m['rms_pos_err_m']:.3g} m, max_pos_err "
                f"{m['max_pos_err_m']:.3g} m, diverged {m['diverged']}, rejected_commands "
                f"{sim['rejected_commands']}, missed_commands {sim['missed_commands']}, "
                f"resends {sim['resends']}")


def run_cell_in_process(scenario: ScenarioSource | None = None, *, mode: str | None = None,
                        controller_node: Callable[..., Node] | None = None,
                        duration: float | None = None, disturbance: Any = None,
                        timing: str = "lockstep", wall_timeout: float | None = None,
                        domain_id: int | None = None,
                        simulator_parameters: Mapping[str, Any] | None = None,
                        controller_parameters: Mapping[str, Any] | None = None,
                        trajectory_parameters: Mapping[str, Any] | None = None,
                        **changes: Any) -> CellResult:
    """Run the cell in this process (module docstring) and hand back its trace and metrics.

    scenario: what ``rrr3_study.scenario.resolve`` takes (a packaged scenario name, a YAML path,
    a mapping of scenario keys, a Scenario; None: the defaults); mode, duration [s sim time],
    disturbance (a named disturbance such as 'none', 'harmonic', or a mapping) and any other
    scenario key in ``changes`` (controller_overrides={'<law>.<param>': ...}, initial_offset...)
    replace the scenario's. controller_node: a node of one's own instead of the cell's
    controller node (not with ``mode``). timing: 'lockstep' (default) or 'realtime'.
    wall_timeout [s]: the bound of the whole run. domain_id: the DDS domain (None:
    ``private_domain()``). simulator_, controller_, trajectory_parameters: extra node parameters
    (docs/nodes.md). Raises CellError when the run did not finish (a controller that stopped
    answering: the simulator's command_timeout), ScenarioError for a bad scenario key.
    """
    if isinstance(controller_node, Node):
        raise CellError("run_cell_in_process: controller_node takes what makes the node (its class "
                        "or a function of context), not a node: the node must be made in the "
                        "run's private context, which exists only during the run")
    if controller_node is not None and mode is not None:
        raise CellError("run_cell_in_process: mode selects the law of the cell's controller node "
                        "and controller_node replaces that node: give one of them")
    if mode is not None:
        changes["mode"] = mode
    if duration is not None:
        changes["duration"] = float(duration)
    if disturbance is not None:
        changes["disturbance"] = disturbance
    resolved = resolve({} if scenario is None else scenario, **changes)
    domain = private_domain() if domain_id is None else int(domain_id)
    _load_kernels(resolved)
    res = cell_run.run_cell(resolved, timing=timing,
                            wall_timeout=wall_timeout, simulator_parameters=simulator_parameters,
                            controller_parameters=controller_parameters,
                            trajectory_parameters=trajectory_parameters,
                            controller_node=controller_node, domain_id=domain)
    trace = res.trace
    summary = {"scenario": res.scenario.name, "mode": trace.mode, "timing": res.timing,
               "steps": res.steps, "sim_time_s": res.steps * resolved.dt, "wall_s": res.wall_s,
               "rtf": res.rtf, "domain_id": domain, "simulator": dict(res.simulator_status),
               "controller": dict(res.controller)}
    return CellResult(trace, res.metrics, summary, res)
