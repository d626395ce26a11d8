"""The ``cell`` executable: a scenario through the one-process cell (rrr3_bringup.cell_run).

    ros2 run rrr3_bringup cell --ros-args -p scenario:=demo -p output_dir:=results/demo
    ros2 run rrr3_bringup cell --ros-args -p scenario:=demo -p control_rate_hz:=250.0

Parameters: config/cell.yaml (declared with descriptors; a bad or unknown one exits 2), read by
``rrr3_common.entry_point.run_batch`` like every batch job's. The run itself is
``cell_run.run_cell``; with ``output_dir`` the executable writes ``cell_summary.json`` and, when
recorded and ``report`` is true, the bag's own analysis (rrr3_bringup.report: metrics.json and the
figures). ``control_rate_hz`` (0: the plant rate) makes the run a sampled-data one (``run_cell``'s
control_rate_hz: the controller answers every plant rate / control_rate_hz-th plant step, its
command held between; a rate that does not divide the plant rate fails the run, exit 1, before
anything starts; cell_summary.json names the rate). ``smoke_test`` makes a 0.02 s run without
recording. The run is isolated: a DDS domain of its own unless ROS_DOMAIN_ID or ``domain_id`` names
one (rrr3_bringup.isolation). Exit code 0 when the scenario ran (and on SIGINT/SIGTERM: the run
stops between two spins of its executor, the bag is finalised, ``interrupted`` is logged), 2 for a
bad or unknown parameter, 1 when the run failed.

It re-exports the library names run_cell, CellResult, format_table (from cell_run),
graph_parameter_values and launch_parameter_values (from graph_parameters).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rclpy.executors import ExternalShutdownException

from rrr3_common.entry_point import EXIT_FAILED, EXIT_OK, EXIT_REFUSED, StopRequest, run_batch
from rrr3_common.params import ParamSpec, load_node_settings
from rrr3_control.errors import ControlError
from rrr3_model.errors import ModelError
from rrr3_sim.errors import SimError
from rrr3_study.scenario import ResolvedScenario, resolve

from .cell_run import EXECUTORS, CellResult, format_table, graph_parameters, run_cell
from .errors import PROJECT_ERRORS, CellInterrupted
from .graph_parameters import (
    graph_parameter_values,
    launch_parameter_values,
    live_view_parameters,
    scenario_changes,
)
from .isolation import choose_domain, isolate

__all__ = ["CellResult", "EXECUTORS", "CELL_SETTINGS", "CELL_SPECS", "graph_parameter_values",
           "launch_parameter_values", "graph_parameters", "run_cell", "format_table", "main"]

#: The cell executable's own parameters: defaults and descriptors (config/cell.yaml).
CELL_SETTINGS = load_node_settings("rrr3_bringup", "cell")
CELL_SPECS: Mapping[str, ParamSpec] = CELL_SETTINGS.specs
#: Smoke test run length [s of simulation].
SMOKE_DURATION_S = 0.02
#: Errors of a run that end the executable with EXIT_FAILED (logged, no traceback).
RUN_ERRORS = (*PROJECT_ERRORS, ControlError, SimError, ModelError, ValueError)


def _summary(r: CellResult, control_rate_hz: float) -> dict[str, Any]:
    """What cell_summary.json holds for the run ``r`` at ``control_rate_hz`` [Hz] (the plant
    rate 1 / dt when it ran at the plant rate)."""
    return {"scenario": r.scenario.name, "mode": r.trace.mode,
            "disturbance": dict(r.scenario.disturbance), "duration_s": r.scenario.duration,
            "timing": r.timing, "control_rate_hz": control_rate_hz,
            "steps": r.steps, "wall_s": r.wall_s, "rtf": r.rtf,
            "metrics": r.metrics, "simulator": r.simulator_status, "controller": r.controller,
            "bag": r.bag}


def _scenario(p: Mapping[str, Any], smoke: bool = False) -> ResolvedScenario:
    """The resolved scenario of the parameters ``p``: its mode and duration when given (smoke:
    0.02 s)."""
    duration = SMOKE_DURATION_S if smoke else (p["duration"] if p["duration"] > 0 else None)
    return resolve(p["scenario"], **scenario_changes(p["mode"], "", duration))


def _smoke(_folder: str, _logger) -> str:
    """The smoke test's tiny job (like report's and reproduce's, it does not see the other
    parameters): the default scenario for 0.02 s with the default timing and executor, not
    recorded."""
    p = CELL_SETTINGS.defaults
    result = run_cell(_scenario(p, smoke=True), timing=p["timing"], executor=p["executor"])
    return f"{result.steps} steps, rms_pos_err {1e3 * result.metrics['rms_pos_err_m']:.4f} mm"


def _job(p: dict[str, Any], _own: list[str], logger, stop: StopRequest | None = None) -> int:
    """The run of the parameters ``p`` (config/cell.yaml); returns the exit code. stop: the
    stop request the run polls (SIGINT/SIGTERM: the run ends, nothing is written, exit 0)."""
    try:
        if p["domain_id"] >= 0:
            logger.info(isolate(p["domain_id"]).describe())
        scenario = _scenario(p)
        out = Path(p["output_dir"]) if p["output_dir"] else None
        rate = f", control rate {p['control_rate_hz']:g} Hz" if p["control_rate_hz"] else ""
        logger.info(f"running scenario {scenario.name!r}: mode {scenario.mode}, disturbance "
                    f"{scenario.disturbance.get('model')}, {scenario.duration} s, timing "
                    f"{p['timing']}, executor {p['executor']}{rate}"
                    + (f", output {out}" if out else ""))
        logger.info("ready")
        result = run_cell(scenario, timing=p["timing"], executor=p["executor"], output_dir=out,
                          record=bool(p["record"]) and out is not None,
                          overwrite=bool(p["overwrite"]), wall_timeout=p["wall_timeout"] or None,
                          stop=stop, simulator_parameters=live_view_parameters(p),
                          control_rate_hz=p["control_rate_hz"])
        print(format_table([result]), flush=True)
        print(f"{result.steps} steps in {result.wall_s:.2f} s wall (real-time factor "
              f"{result.rtf:.2f}); simulator {result.simulator_status}; controller "
              f"{result.controller}", flush=True)
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            summary = _summary(result, p["control_rate_hz"] or 1.0 / scenario.dt)
            (out / "cell_summary.json").write_text(json.dumps(summary, indent=2))
            logger.info(f"summary written to {out / 'cell_summary.json'}")
            if result.bag and p["report"]:
                from .report import report_run  # the bag's own analysis

                report_run(result.bag, out, label=scenario.name,
                           animation="gif" if p["animation"] else "")
                logger.info(f"report (metrics.json, figures) of {result.bag} written to {out}")
        return 0
    except (ExternalShutdownException, CellInterrupted):
        return EXIT_OK
    except RUN_ERRORS as exc:
        logger.error(f"cell: {exc}")
        return EXIT_FAILED


def main(args: list | None = None) -> int:
    """``ros2 run rrr3_bringup cell --ros-args -p scenario:=demo -p output_dir:=results/demo``
    (module docstring); returns the exit code. The run takes a DDS domain of its own unless
    ROS_DOMAIN_ID or the domain_id parameter says otherwise (rrr3_bringup.isolation), chosen
    before any rclpy context exists."""
    refused = choose_domain("cell", EXIT_REFUSED)
    if refused is not None:
        return refused
    stop = StopRequest()
    return run_batch("cell", CELL_SETTINGS, sys.argv if args is None else args,
                     lambda p, own, logger: _job(p, own, logger, stop), smoke_job=_smoke,
                     job_errors=RUN_ERRORS, stop=stop, ignore_late_signals=args is None)


if __name__ == "__main__":
    raise SystemExit(main())
