"""The ``report`` command: bag(s) -> metrics.json and the paper-style PNG figures.

    ros2 run rrr3_bringup report BAG [BAG ...] [-o OUT] [--label NAME ...] [--overlay NAME]
    python -m rrr3_bringup.report results/demo/bag -o results/demo/report

One bag: ``OUT/metrics.json`` (the metrics of rrr3_study.metrics) and ``path.png``,
``torques.png``, ``error.png`` and, when the bag has a disturbance or an AFC estimate,
``disturbance.png``. Several bags: per bag a sub-folder ``OUT/<label>/`` as above, plus
``OUT/metrics.json`` keyed by label and overlay figures ``OUT/<overlay>_{path,torques,error,
disturbance}.png`` (all runs in one figure). Labels default to the bag folder names.
With ``-p animation:=true`` each bag's folder also gets ``animation.gif`` (``-p
animation_format:=mp4``: ``animation.mp4``): the mechanism moving (rrr3_study.animation).

A bag is read with rosbags' AnyReader and its own message definitions (bag_io.read_run): MCAP or
sqlite3, recorded by our recorder or by ``ros2 bag record`` of the cell's topics (at least
/setpoint, /platform/state and /controller/status or /actuators/command).
With ``--ros-args -p smoke_test:=true`` it does a tiny job (executables contract): a 0.02 s cell
run recorded into a temporary folder, reported from that bag. ROS parameters: config/report.yaml
(declared with descriptors; an unknown or bad one exits 2). Messages go to the ROS log.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from rrr3_control.registry import is_afc_mode
from rrr3_recording.bag_io import read_run
from rrr3_recording.errors import BagReadError
from rrr3_study.errors import ReportError
from rrr3_study.metrics import tracking_metrics
from rrr3_study.run_data import RunData

__all__ = ["run_metrics", "segment_metrics", "coverage_note", "open_run", "run_report_metrics",
           "report_run_data",
           "report_run", "report_overlay", "report", "smoke_job", "main"]


def _stderr(msg: str) -> None:
    print(f"report: WARNING: {msg}", file=sys.stderr)


def run_metrics(run: RunData) -> dict[str, Any]:
    """The tracking metrics of a recorded run (rrr3_study.metrics.tracking_metrics)."""
    return tracking_metrics(run.t, run.desired_pose, run.actual_pose, run.torque, run.saturated,
                            disturbance=run.disturbance,
                            disturbance_estimate=run.disturbance_estimate,
                            afc=run.afc)


def segment_metrics(run: RunData) -> list[dict[str, Any]]:
    """Per mode segment (the run cut at each mode switch read from /controller/status): mode,
    t_start, t_end [s], steps, and the metrics over that segment's samples alone (AFC judged
    by the segment's own mode)."""
    out = []
    for mode, i0, i1 in run.segments:
        sl = slice(i0, i1)
        m = tracking_metrics(run.t[sl], run.desired_pose[sl], run.actual_pose[sl], run.torque[sl],
                             run.saturated[sl],
                             disturbance=None if run.disturbance is None else run.disturbance[sl],
                             disturbance_estimate=None if run.disturbance_estimate is None
                             else run.disturbance_estimate[sl], afc=is_afc_mode(mode))
        out.append({"mode": mode, "t_start": float(run.t[i0]), "t_end": float(run.t[i1 - 1]),
                    "steps": int(i1 - i0), **m})
    return out


def coverage_note(run: RunData) -> str:
    """'' for complete data, else one line saying what is missing (for titles and warnings)."""
    if run.complete:
        return ""
    parts = []
    for topic, c in run.coverage.get("topics", {}).items():
        if c["missing"] or c["duplicates"]:
            what = [f"{100 * c['fraction']:.1f} % of steps"]
            if c["missing_start"]:
                what.append("start missing")
            if c["gap_count"]:
                what.append(f"{c['gap_count']} gaps")
            if c["duplicates"]:
                what.append(f"{c['duplicates']} duplicates")
            parts.append(f"{topic}: {', '.join(what)}")
    return "incomplete data: " + "; ".join(parts)


def _describe(run: RunData) -> str:
    dist = run.disturbance_model and f"disturbance {run.disturbance_model}"
    parts = [p for p in (run.label, dist) if p]
    if not run.complete:
        parts.append("INCOMPLETE DATA")
    return ", ".join(parts)


def _figures(runs: Mapping[str, RunData], out: Path, prefix: str, what: str) -> list[Path]:
    # matplotlib only where figures are drawn: a run's metrics alone (cell_processes after every
    # recorded run, reproduce with figures:=false) do not pay its import (~0.8 s of CPU)
    from rrr3_study import plots

    return plots.run_figures(runs, out, prefix, what)  # the figure set is the study's


def open_run(bag: str | Path, warn: Callable[[str], None] = _stderr) -> RunData:
    """read_run, after ``reindex`` (with a warning) when the bag has no metadata.yaml (a killed
    recorder); a warning when the data are incomplete."""
    path = Path(bag)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        from rrr3_recording.reindex import reindex

        warn(f"{path} has no metadata.yaml (recorder killed?); reindexing it from its storage file")
        result = reindex(path)
        warn(f"{path}: reindexed, {result['message_count']} messages recovered"
             + (f" (the file was cut: {result['error']})" if result["truncated"] else ""))
    run = read_run(path)
    note = coverage_note(run)
    if note:
        warn(f"{path}: metrics over {note}")
    return run


def run_report_metrics(run: RunData) -> dict[str, Any]:
    """metrics.json of one run: the metrics, ``data_complete``, ``data_note``, ``modes``, the
    per-segment metrics (``segments``) and the ``coverage`` section."""
    metrics = run_metrics(run)
    metrics["data_complete"] = run.complete
    metrics["data_note"] = coverage_note(run)
    metrics["modes"] = list(run.modes)
    metrics["segments"] = segment_metrics(run) if len(run.segments) > 1 else []
    metrics["coverage"] = run.coverage
    return metrics


def report_run(bag: str | Path, out_dir: str | Path, label: str = "",
               warn: Callable[[str], None] = _stderr, animation: str = "") -> dict[str, Any]:
    """Metrics and figures of one bag into ``out_dir``; returns the metrics (also in metrics.json).
    animation: '' (none), 'gif' or 'mp4': also ``out_dir/animation.<animation>``."""
    return report_run_data(open_run(bag, warn), out_dir, label or Path(bag).name, animation)


def report_run_data(run: RunData, out_dir: str | Path, label: str, animation: str = "",
                    figures: bool = True) -> dict[str, Any]:
    """``report_run`` of a run already read (``open_run``): metrics.json, the figures unless
    ``figures`` is False, and the animation when asked; returns the metrics."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = run_report_metrics(run)
    if figures:
        _figures({label: run}, out, "", _describe(run) or label)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if animation:
        from rrr3_study.animation import render_animation

        render_animation(run.t, run.desired_pose, run.actual_pose, out / f"animation.{animation}",
                         title=f"{label}: {_describe(run)}")
    return metrics


def report_overlay(runs: Mapping[str, RunData], out_dir: str | Path, name: str,
                   what: str = "") -> list[Path]:
    """Overlay figures of several runs (label -> RunData) named ``<name>_*.png`` in ``out_dir``."""
    if not runs:
        raise ReportError("report: no runs to overlay")
    return _figures(runs, Path(out_dir), f"{name}_", what or ", ".join(runs))


def report(bags: Sequence[str | Path], out_dir: str | Path, labels: Sequence[str] | None = None,
           overlay: str = "overlay", warn: Callable[[str], None] = _stderr,
           animation: str = "") -> dict[str, Any]:
    """Report on one or several bags (see the module docstring); returns what metrics.json holds."""
    if not bags:
        raise ReportError("report: give at least one bag")
    labels = list(labels) if labels else [Path(b).name for b in bags]
    if len(labels) != len(bags) or len(set(labels)) != len(labels):
        raise ReportError(f"report: need one distinct label per bag, got {labels} for "
                          f"{len(bags)} bags")
    out = Path(out_dir)
    if len(bags) == 1:
        return report_run(bags[0], out, labels[0], warn, animation)
    runs, table = {}, {}
    for bag, label in zip(bags, labels, strict=True):
        runs[label] = open_run(bag, warn)
        table[label] = report_run_data(runs[label], out / label, label, animation)
    what = ", ".join(k + ("" if r.complete else " (INCOMPLETE DATA)") for k, r in runs.items())
    report_overlay(runs, out, overlay, what)
    (out / "metrics.json").write_text(json.dumps(table, indent=2) + "\n")
    return table


def smoke_job(folder: str | Path) -> dict[str, Any]:
    """The smoke test's tiny job: the demo scenario for 0.02 s through the cell, recorded into
    ``folder/bag`` and reported into ``folder/report``; returns the bag's metrics."""
    from rrr3_study.scenario import resolve

    from .cell_run import run_cell  # ROS: only for this job (cell_run imports no report)

    scenario = resolve("demo", duration=0.02, name="report_smoke")
    result = run_cell(scenario, output_dir=folder, record=True)
    if result.bag is None:
        raise ReportError("report: the smoke run recorded no bag")
    return report_run(result.bag, Path(folder) / "report", label="smoke")


def main(argv: list[str] | None = None) -> int:
    """Entry point; exit code 0 on success and on SIGINT (executables contract), 1 on an error,
    2 for a bad or unknown ROS parameter."""
    from rrr3_common.entry_point import run_batch
    from rrr3_common.params import load_node_settings

    from .errors import PROJECT_ERRORS

    def smoke(folder: str, _logger) -> str:
        metrics = smoke_job(folder)
        return f"a 0.02 s run reported, rms_pos_err {1e3 * metrics['rms_pos_err_m']:.4f} mm"

    return run_batch("report", load_node_settings("rrr3_bringup", "report"),
                     sys.argv if argv is None else argv, _job, smoke_job=smoke,
                     job_errors=PROJECT_ERRORS)


def _job(ros: dict, own: list[str], logger) -> int:
    from rrr3_common.entry_point import EXIT_FAILED

    parser = argparse.ArgumentParser(prog="report",
                                     description="metrics.json and paper-style figures from "
                                                 "rosbag2 bags")
    parser.add_argument("bags", nargs="+", type=Path,
                        help="rosbag2 bag directories (MCAP or sqlite3)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="output folder (default: <bag>_report)")
    parser.add_argument("--label", action="append", default=None,
                        help="label per bag (repeat), default: folder names")
    parser.add_argument("--overlay", default="overlay", help="file prefix of the overlay figures")
    args = parser.parse_args(own)
    out = args.output or args.bags[0].with_name(args.bags[0].name + "_report")
    try:
        result = report(args.bags, out, args.label, args.overlay, warn=logger.warning,
                        animation=ros["animation_format"] if ros["animation"] else "")
    except (BagReadError, ReportError) as exc:
        logger.error(str(exc))
        return EXIT_FAILED
    print(json.dumps(result, indent=2))
    logger.info(f"report written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
