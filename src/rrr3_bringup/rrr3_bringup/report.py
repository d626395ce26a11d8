"""The ``report`` command: bag(s) -> metrics.json and the paper-style PNG figures.

    ros2 run rrr3_bringup report BAG [BAG ...] [-o OUT] [--label NAME ...] [--overlay NAME]
    python -m rrr3_bringup.report results/demo/bag -o results/demo/report

One bag: ``OUT/metrics.json`` (the metrics of rrr3_bringup.metrics) and ``path.png``,
``torques.png``, ``error.png`` and, when the bag has a disturbance or an AFC estimate,
``disturbance.png``. Several bags: per bag a sub-folder ``OUT/<label>/`` as above, plus
``OUT/metrics.json`` keyed by label and overlay figures ``OUT/<overlay>_{path,torques,error,
disturbance}.png`` (all runs in one figure). Labels default to the bag folder names.
With ``-p animation:=true`` each bag's folder also gets ``animation.gif`` (``-p
animation_format:=mp4``: ``animation.mp4``): the mechanism moving (rrr3_bringup.animation).

A bag is read with rosbags' AnyReader and its own message definitions (bag_io.read_run): MCAP or
sqlite3, recorded by our recorder or by ``ros2 bag record`` of the cell's topics (at least
/setpoint, /platform/state and /controller/status or /actuators/command).
With ``--ros-args -p smoke_test:=true`` it does a tiny job (executables contract): a 0.02 s cell
run recorded into a temporary folder, reported from that bag. ROS parameters: config/report.yaml
(declared with descriptors; an unknown or bad one exits 2). Messages go to the ROS log.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from . import plots
from .bag_io import RunData, read_run
from .errors import BagReadError, ReportError
from .metrics import tracking_metrics

__all__ = ["run_metrics", "report_run", "report_overlay", "report", "smoke_job", "main"]


def run_metrics(run: RunData) -> Dict[str, Any]:
    """The issue-5 metrics of a recorded run (rrr3_bringup.metrics.tracking_metrics)."""
    return tracking_metrics(run.t, run.desired_pose, run.actual_pose, run.torque, run.saturated,
                            disturbance=run.disturbance, disturbance_estimate=run.disturbance_estimate,
                            afc=run.afc)


def _describe(run: RunData) -> str:
    parts = [p for p in (run.mode, run.disturbance_model and f"disturbance {run.disturbance_model}") if p]
    return ", ".join(parts)


def _has_disturbance_plot(runs: Mapping[str, RunData]) -> bool:
    return any((r.disturbance is not None and r.disturbance_model not in ("", "none")) or r.afc for r in runs.values())


def _figures(runs: Mapping[str, RunData], out: Path, prefix: str, what: str) -> List[Path]:
    files = [plots.path_figure(runs, out / f"{prefix}path.png", f"Path in the plane: desired vs actual\n({what})"),
             plots.torque_figure(runs, out / f"{prefix}torques.png", f"Actuated joint torques\n({what})"),
             plots.error_figure(runs, out / f"{prefix}error.png", f"Tracking error (desired minus actual)\n({what})")]
    if _has_disturbance_plot(runs):
        files.append(plots.disturbance_figure(runs, out / f"{prefix}disturbance.png", joint=1,
                                              title=f"Disturbance on joint 1: applied vs AFC estimate\n({what})"))
    return files


def report_run(bag: Union[str, Path], out_dir: Union[str, Path], label: str = "",
               animation: str = "") -> Dict[str, Any]:
    """Metrics and figures of one bag into ``out_dir``; returns the metrics (also in metrics.json).
    animation: '' (none), 'gif' or 'mp4': also ``out_dir/animation.<animation>``."""
    run = read_run(bag)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = run_metrics(run)
    label = label or Path(bag).name
    _figures({label: run}, out, "", _describe(run) or label)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if animation:
        from .animation import render_animation

        render_animation(run.t, run.desired_pose, run.actual_pose, out / f"animation.{animation}",
                         title=f"{label}: {_describe(run)}")
    return metrics


def report_overlay(runs: Mapping[str, RunData], out_dir: Union[str, Path], name: str, what: str = "") -> List[Path]:
    """Overlay figures of several runs (label -> RunData) named ``<name>_*.png`` in ``out_dir``."""
    if not runs:
        raise ReportError("report: no runs to overlay")
    return _figures(runs, Path(out_dir), f"{name}_", what or ", ".join(runs))


def report(bags: Sequence[Union[str, Path]], out_dir: Union[str, Path], labels: Optional[Sequence[str]] = None,
           overlay: str = "overlay", animation: str = "") -> Dict[str, Any]:
    """Report on one or several bags (see the module docstring); returns what metrics.json holds."""
    if not bags:
        raise ReportError("report: give at least one bag")
    labels = list(labels) if labels else [Path(b).name for b in bags]
    if len(labels) != len(bags) or len(set(labels)) != len(labels):
        raise ReportError(f"report: need one distinct label per bag, got {labels} for {len(bags)} bags")
    out = Path(out_dir)
    if len(bags) == 1:
        return report_run(bags[0], out, labels[0], animation)
    runs, table = {}, {}
    for bag, label in zip(bags, labels):
        runs[label] = read_run(bag)
        table[label] = report_run(bag, out / label, label, animation)
    report_overlay(runs, out, overlay)
    (out / "metrics.json").write_text(json.dumps(table, indent=2) + "\n")
    return table


def smoke_job(folder: Union[str, Path]) -> Dict[str, Any]:
    """The smoke test's tiny job: the demo scenario for 0.02 s through the cell, recorded into
    ``folder/bag`` and reported into ``folder/report``; returns the bag's metrics."""
    from .cell import run_cell  # ROS: only for this job
    from .scenario import resolve_scenario

    scenario = dataclasses.replace(resolve_scenario("demo"), duration=0.02, name="report_smoke")
    result = run_cell(scenario, output_dir=folder, record=True)
    return report_run(result.bag, Path(folder) / "report", label="smoke")


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point; exit code 0 on success and on SIGINT (executables contract), 1 on an error,
    2 for a bad or unknown ROS parameter."""
    from rrr3_common.entry_point import run_batch
    from rrr3_common.params import load_node_settings

    from .errors import BringupError

    def smoke(folder: str, logger) -> str:
        metrics = smoke_job(folder)
        return f"a 0.02 s run reported, rms_pos_err {1e3 * metrics['rms_pos_err_m']:.4f} mm"

    return run_batch("report", load_node_settings("rrr3_bringup", "report"),
                     sys.argv if argv is None else argv, _job, smoke_job=smoke, job_errors=(BringupError,))


def _job(ros: dict, own: List[str], logger) -> int:
    from rrr3_common.entry_point import EXIT_FAILED

    parser = argparse.ArgumentParser(prog="report", description="metrics.json and paper-style figures from rosbag2 bags")
    parser.add_argument("bags", nargs="+", type=Path, help="rosbag2 bag directories (MCAP or sqlite3)")
    parser.add_argument("-o", "--output", type=Path, default=None, help="output folder (default: <bag>_report)")
    parser.add_argument("--label", action="append", default=None, help="label per bag (repeat), default: folder names")
    parser.add_argument("--overlay", default="overlay", help="file prefix of the overlay figures")
    args = parser.parse_args(own)
    out = args.output or args.bags[0].with_name(args.bags[0].name + "_report")
    try:
        result = report(args.bags, out, args.label, args.overlay,
                        ros["animation_format"] if ros["animation"] else "")
    except (BagReadError, ReportError) as exc:
        logger.error(str(exc))
        return EXIT_FAILED
    print(json.dumps(result, indent=2))
    logger.info(f"report written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
