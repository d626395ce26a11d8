"""The ``compare`` command: any runs side by side, one table and overlay figures.

    ros2 run rrr3_bringup compare INPUT [INPUT ...] [-o OUT] [--label NAME ...] [--ros-args -p ...]
    ros2 run rrr3_bringup compare results/demo/bag demo:rac demo:example_ctc -o results/cmp

An INPUT is a bag folder, a scenario (a packaged name or a YAML path) or SCENARIO:MODE (the
scenario with another controller mode, a built-in one or a plug-in law): rrr3_study.compare. The
scenarios run ROS-free (rrr3_study.closed_loop); a bag is read and measured as the report does it
(report.open_run, report.run_report_metrics). Writes ``comparison.md``, ``comparison.csv``,
``comparison.json`` and the overlay figures ``<prefix>_*.png`` into ``-o`` (default: the
``output_dir`` parameter) and prints the Markdown table. ROS parameters: config/compare.yaml
(duration, engine, figures, prefix, output_dir, smoke_test). Exit 0; 2 for a bad input (no such bag
or scenario, an unknown mode, a mode given to a bag, clashing labels) or a bad ROS parameter,
before any run starts; 1 when a run or the writing fails. A core module (importing it imports no
rclpy: ``main`` does, through rrr3_common.entry_point).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rrr3_common.params import load_node_settings
from rrr3_recording.errors import RecordingError
from rrr3_study.compare import BagOpener, compare, parse_inputs, write_comparison
from rrr3_study.errors import CompareError
from rrr3_study.run_data import RunData

from .errors import PROJECT_ERRORS
from .report import open_run, run_report_metrics

__all__ = ["bag_opener", "main"]


def bag_opener(warn: Callable[[str], None]) -> BagOpener:
    """``open_bag`` for rrr3_study.compare: the report's reader and metrics; warnings to
    ``warn``."""

    def open_bag(path: Path) -> tuple[RunData, dict[str, Any]]:
        run = open_run(path, warn)
        return run, run_report_metrics(run)

    return open_bag


def _job(ros: dict, own: list[str], logger) -> int:
    from rrr3_common.entry_point import EXIT_FAILED, EXIT_OK, EXIT_REFUSED

    parser = argparse.ArgumentParser(
        prog="compare", description="runs side by side: one table and overlay figures from bags "
                                    "and ROS-free scenario runs")
    parser.add_argument("inputs", nargs="+",
                        help="bag folder, scenario (packaged name or YAML path) or SCENARIO:MODE")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="output folder (default: the 'output_dir' parameter)")
    parser.add_argument("--label", action="append", default=None,
                        help="label per input (repeat, in input order); default: the bag folder "
                             "name, the scenario name and :MODE")
    args = parser.parse_args(own)
    out = args.output or Path(ros["output_dir"] or ".")
    duration = float(ros["duration"]) or None
    try:
        inputs = parse_inputs(args.inputs, args.label)
    except CompareError as exc:
        logger.error(str(exc))
        return EXIT_REFUSED
    try:
        comparison = compare(inputs, open_bag=bag_opener(logger.warning), duration=duration,
                             engine=str(ros["engine"]), log=logger.info)
    except (CompareError, RecordingError) as exc:  # every input is checked before a run
        logger.error(str(exc))
        return EXIT_REFUSED
    except PROJECT_ERRORS as exc:
        logger.error(f"a run failed: {exc}")
        return EXIT_FAILED
    try:
        write_comparison(comparison, out, prefix=str(ros["prefix"]), figures=bool(ros["figures"]))
    except (*PROJECT_ERRORS, OSError) as exc:
        logger.error(f"could not write the comparison: {exc}")
        return EXIT_FAILED
    print(comparison.markdown())
    logger.info(f"comparison of {len(comparison.runs)} runs written to {out}")
    return EXIT_OK


def _smoke(folder: str, _logger) -> str:
    comparison = compare(["demo:rac", "demo:flrac_afc"], duration=0.02)
    write_comparison(comparison, folder, figures=False)
    rms = ", ".join(f"{r.label} {1e3 * r.metrics['rms_pos_err_m']:.4f} mm" for r in comparison.runs)
    return f"2 runs of 0.02 s compared (rms_pos_err {rms})"


def main(argv: list[str] | None = None) -> int:
    """Entry point (module docstring): exit 0 on success and on SIGINT, 1 when a run fails, 2 for
    a bad input or a bad or unknown ROS parameter (config/compare.yaml)."""
    from rrr3_common.entry_point import run_batch  # ROS: only the executable (a core module)

    return run_batch("compare", load_node_settings("rrr3_bringup", "compare"),
                     sys.argv if argv is None else argv, _job, smoke_job=_smoke,
                     job_errors=PROJECT_ERRORS)


if __name__ == "__main__":
    sys.exit(main())
