"""The sweep executable: ``ros2 run rrr3_bringup sweep <spec> [-o folder] [--ros-args -p ...]``.

A thin runner over ``rrr3_study.sweep`` (the ROS-free sweep): its ROS parameters (config/sweep.yaml:
output_dir, workers, scheduler, figures, engine) are read through rrr3_common.entry_point.run_batch,
the spec and rows are the study's. ``python -m rrr3_study.sweep`` runs the same sweep without ROS.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rrr3_common.entry_point import EXIT_FAILED, EXIT_OK, run_batch
from rrr3_common.params import load_node_settings
from rrr3_study.errors import ScenarioError, SweepError
from rrr3_study.sweep import SweepSpec, list_sweeps, load_sweep_spec, run_sweep

from .errors import PROJECT_ERRORS

__all__ = ["main"]


def _job(ros: dict, own: list[str], logger) -> int:
    parser = argparse.ArgumentParser(
        prog="sweep", description="ROS-free closed-loop runs over scenario keys"
    )
    parser.add_argument(
        "spec", help="sweep spec YAML, or a packaged name: " + ", ".join(list_sweeps())
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="output folder (default: the 'output_dir' parameter / <spec name>)",
    )
    args = parser.parse_args(own)
    try:
        spec = load_sweep_spec(args.spec)
        out = args.output or Path(ros["output_dir"] or ".") / spec.name
        run_sweep(
            spec,
            out,
            workers=int(ros["workers"]),
            scheduler=ros["scheduler"] or None,
            figures=bool(ros["figures"]),
            log=logger.info,
            engine=str(ros["engine"]),
        )
    except (SweepError, ScenarioError, OSError) as exc:
        logger.error(str(exc))
        return EXIT_FAILED
    return EXIT_OK


def _smoke(folder: str, _logger) -> str:
    spec = SweepSpec(
        name="smoke",
        base={"mode": "rac", "duration": 0.02},
        grid={"controller_overrides.kp": [60.0, 80.0]},
    )
    df = run_sweep(spec, folder, workers=1, progress=False, figures=False)
    return f"a 2-run sweep of 0.02 s runs, {len(df)} rows"


def main(argv: list[str] | None = None) -> int:
    """``ros2 run rrr3_bringup sweep <spec> [-o folder] --ros-args -p scheduler:=<address>``: exit
    0 on success and on SIGINT (the rows finished so far are kept), 1 on an error, 2 for a bad or
    unknown ROS parameter (config/sweep.yaml)."""
    return run_batch(
        "sweep",
        load_node_settings("rrr3_bringup", "sweep"),
        sys.argv if argv is None else argv,
        _job,
        smoke_job=_smoke,
        job_errors=PROJECT_ERRORS,
    )
