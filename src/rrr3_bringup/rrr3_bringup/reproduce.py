"""The ``reproduce`` command (``make reproduce``): the paper's six runs through the ROS graph.

    ros2 run rrr3_bringup reproduce [--duration 5.0] [--output results/reproduction]
    ros2 run rrr3_bringup reproduce --ros-args -p output_dir:=results/reproduction -p duration:=1.0

Parameters (config/reproduce.yaml, declared with descriptors; an unknown or bad one exits 2):
output_dir, duration (0 = the path's duration, trajectory.yaml), figures (false: the numbers
without the figures), smoke_test (one 0.02 s run into a temporary folder). The command-line
options, when given, win over the parameters.

Modes rac, flrac, flrac_afc x disturbance none, harmonic (20 sin 50t N m on joint 1,
closed_loop.HARMONIC): each runs in the one-process cell (``cell.run_cell``, lockstep), recorded
by the recorder into ``OUT/<mode>_<disturbance>/bag``, then reported from the bag alone
(``report.report_run_data`` into ``OUT/<mode>_<disturbance>/report/``). ``OUT/metrics.json`` holds
the bag metrics keyed ``"<mode>/<disturbance>"``; ``OUT/table.md`` the table; overlay figures
``OUT/none_*.png`` and ``OUT/harmonic_*.png`` put the three modes in one figure each, and
``OUT/afc_*.png`` the undisturbed and disturbed FLRAC-AFC runs. Two consistency checks, each a
ReproductionError when it fails: the bag holds every control step of the run (the stamps common to
/setpoint, /platform/state and /controller/status are exactly the simulator's steps 0..N-1), and
the metrics from the bag equal those the cell computed from its nodes' in-memory histories (the
same float64 values through CDR and the same metrics code: equal to 1e-12 relative, integers
exactly).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rrr3_common.params import load_node_settings
from rrr3_recording.bag_io import read_run
from rrr3_sim.disturbance import named_disturbance
from rrr3_study.closed_loop import PAPER_DISTURBANCES
from rrr3_study.metrics import METRIC_KEYS, format_metrics_table
from rrr3_study.scenario import resolve

from .errors import CellInterrupted, ReproductionError
from .report import report_overlay, report_run_data

__all__ = ["MODES", "DISTURBANCES", "SETTINGS", "DEFAULT_OUTPUT", "reproduce", "main"]

MODES = ("rac", "flrac", "flrac_afc")
#: The paper's disturbances by name (rrr3_sim config/disturbances.yaml: none, the harmonic one).
DISTURBANCES: dict[str, dict[str, Any]] = {name: named_disturbance(name)
                                           for name in PAPER_DISTURBANCES}
#: The executable's parameters (config/reproduce.yaml).
SETTINGS = load_node_settings("rrr3_bringup", "reproduce")
DEFAULT_OUTPUT = Path(SETTINGS.defaults["output_dir"])


def _clear_bag(bag: Path) -> None:
    """Remove a previous run's bag (only a folder holding a rosbag2 metadata.yaml)."""
    if not bag.exists():
        return
    if not (bag / "metadata.yaml").is_file():
        raise ReproductionError(f"reproduce: {bag} exists and is not a finalised bag; remove "
                                "it by hand")
    shutil.rmtree(bag)


def _agree(a: dict[str, Any], b: dict[str, Any], rtol: float = 1e-12) -> str | None:
    """None when two metric dicts agree, else the first differing key: integers and None exactly,
    floats to ``rtol`` relative (no absolute slack: 0.0 must be 0.0)."""
    for key in METRIC_KEYS:
        x, y = a.get(key), b.get(key)
        if (x is None) != (y is None):
            return key
        if x is None or y is None:  # both
            continue
        if isinstance(x, int) or isinstance(y, int):
            if x != y:
                return key
        elif not np.allclose(x, y, rtol=rtol, atol=0.0):
            return key
    return None


def _missing_steps(bag_t: np.ndarray, run_t: np.ndarray) -> list[float]:
    """Times [s] of the run's control steps (``run_t`` (N,), the simulator's) absent from the bag's
    aligned stamps ``bag_t``, and bag stamps that are no step of the run (compared to the
    microsecond); [] when the bag has exactly the run's steps."""
    have = np.rint(np.asarray(bag_t, dtype=float) * 1e6).astype(np.int64)
    want = np.rint(np.asarray(run_t, dtype=float) * 1e6).astype(np.int64)
    if have.shape == want.shape and np.array_equal(have, want):
        return []
    return [1e-6 * v for v in sorted(set(want.tolist()) ^ set(have.tolist()))]


def reproduce(output_dir: str | Path = DEFAULT_OUTPUT, duration: float | None = None,
              modes: Sequence[str] = MODES, disturbances: Sequence[str] = tuple(DISTURBANCES),
              log=print, stop=None, figures: bool = True) -> dict[str, dict[str, Any]]:
    """Run, record and report every mode x disturbance; returns the metrics keyed '<mode>/<dist>'.

    stop(): a stop request polled by each run (rrr3_common.entry_point.StopRequest): the run in
    progress ends with CellInterrupted (raised from here; metrics.json is not written).

    duration [s] per run: None = the scenario default (the path's duration, trajectory.yaml).
    figures: False writes the metrics, the table and runs.json without any figure."""
    from .cell import run_cell  # ROS: imported only when runs are made

    out = Path(output_dir).absolute()
    out.mkdir(parents=True, exist_ok=True)
    table: dict[str, dict[str, Any]] = {}
    runs: dict[tuple[str, str], Any] = {}
    info: dict[str, Any] = {}
    for dname in disturbances:
        if dname not in DISTURBANCES:
            raise ReproductionError(f"reproduce: unknown disturbance {dname!r}; known: "
                                    f"{sorted(DISTURBANCES)}")
        for mode in modes:
            key, folder = f"{mode}/{dname}", out / f"{mode}_{dname}"
            _clear_bag(folder / "bag")
            extra = {} if duration is None else {"duration": duration}
            scenario = resolve(dict(mode=mode, disturbance=dict(DISTURBANCES[dname]),
                                    name=f"{mode}_{dname}", **extra))
            t0 = time.perf_counter()
            try:
                result = run_cell(scenario, output_dir=folder, record=True, stop=stop)
            except CellInterrupted:
                raise
            except Exception as exc:  # noqa: BLE001 - the cell's own errors carry the reason
                raise ReproductionError(f"reproduce: run {key} failed: {exc}") from exc
            if not result.bag:
                raise ReproductionError(f"reproduce: run {key} produced no bag")
            run = read_run(result.bag)
            gaps = _missing_steps(run.t, result.trace.t)
            if gaps:
                raise ReproductionError(f"reproduce: {key}: the bag does not hold exactly the "
                                        f"run's {result.steps} "
                                        f"control steps: {len(gaps)} missing or extra, "
                                        "first at t = "
                                        f"{[round(g, 6) for g in gaps[:10]]} s; messages per topic "
                                        f"{run.topics} "
                                        "(the recorder lost messages)")
            metrics = report_run_data(run, folder / "report", key, figures=figures)
            diff = _agree(metrics, result.metrics)
            if diff is not None:
                raise ReproductionError(f"reproduce: {key}: metric {diff!r} from the bag "
                                        f"({metrics[diff]}) differs "
                                        f"from the cell's in-memory value ({result.metrics[diff]})")
            table[key] = metrics
            runs[(mode, dname)] = run
            info[key] = {"duration_s": scenario.duration, "bag": str(result.bag),
                         "steps": result.steps, "wall_s": round(result.wall_s, 3),
                         "rtf": round(result.rtf, 4), "simulator": result.simulator_status,
                         "messages": dict(sorted(run.topics.items()))}
            log(f"reproduce: {key}: rms_pos_err {1e3 * metrics['rms_pos_err_m']:.4f} mm, "
                "peak torque "
                f"{[round(v, 2) for v in metrics['peak_torque_nm']]} N m "
                f"({result.steps} steps, {time.perf_counter() - t0:.1f} s wall)")
    for dname in disturbances if figures else ():
        group = {m: runs[(m, dname)] for m in modes if (m, dname) in runs}
        report_overlay(group, out, dname, f"disturbance {dname}")
    if figures and "flrac_afc" in modes and set(disturbances) >= {"none", "harmonic"}:
        report_overlay({f"flrac_afc/{d}": runs[("flrac_afc", d)] for d in ("none", "harmonic")},
                       out, "afc",
                       "FLRAC-AFC with and without the disturbance")
    (out / "metrics.json").write_text(json.dumps(table, indent=2) + "\n")
    durations = sorted({v["duration_s"] for v in info.values()})
    (out / "runs.json").write_text(json.dumps({"duration_s": durations[0] if len(durations) == 1
                                               else durations,
                                               "runs": info}, indent=2) + "\n")
    (out / "table.md").write_text(format_metrics_table(table) + "\n")
    log(f"reproduce: metrics in {out / 'metrics.json'}, table in {out / 'table.md'}")
    return table


def main(argv: list[str] | None = None) -> int:
    """Entry point; exit code 0 on success and on SIGINT (executables contract; the runs made so
    far stay in the output folder, metrics.json is written only at the end), 1 when a run or a
    check failed, 2 for a bad or unknown parameter. Messages go to the ROS log. The runs take a
    DDS domain of their own unless ROS_DOMAIN_ID or the domain_id parameter says otherwise
    (rrr3_bringup.isolation), chosen before any rclpy context exists."""
    from rrr3_common.entry_point import EXIT_REFUSED, StopRequest, run_batch

    from .isolation import choose_domain

    refused = choose_domain("reproduce", EXIT_REFUSED)
    if refused is not None:
        return refused

    # a tiny job: one short run, recorded, checked and reported
    def smoke(folder: str, logger) -> str:
        table = reproduce(folder, 0.02, modes=("flrac_afc",), disturbances=("harmonic",),
                          log=logger.info)
        return f"{sorted(table)} reproduced"

    stop = StopRequest()
    return run_batch("reproduce", SETTINGS, sys.argv if argv is None else argv,
                     lambda ros, own, logger: _job(ros, own, logger, stop), smoke_job=smoke,
                     job_errors=(ReproductionError,),
                     interrupted="interrupted; metrics.json not written", stop=stop,
                     ignore_late_signals=argv is None)


def _job(ros: dict, own: list[str], logger, stop=None) -> int:
    from rrr3_common.entry_point import EXIT_FAILED, EXIT_REFUSED

    parser = argparse.ArgumentParser(prog="reproduce",
                                     description="the paper's six runs through the ROS graph")
    parser.add_argument("--duration", type=float, default=ros["duration"],
                        help="simulated seconds per run; 0 = the path's duration (trajectory.yaml)")
    parser.add_argument("--output", type=Path, default=Path(ros["output_dir"]),
                        help="results folder")
    args = parser.parse_args(own)
    if ros["domain_id"] >= 0:
        from .isolation import isolate

        logger.info(isolate(ros["domain_id"]).describe())
    if not args.duration >= 0:
        logger.error(f"refused to start: --duration must be >= 0 s, got {args.duration}")
        return EXIT_REFUSED
    logger.info("ready")
    try:
        reproduce(args.output, args.duration or None, log=logger.info, stop=stop,
                  figures=ros["figures"])
    except CellInterrupted:
        return 0
    except ReproductionError as exc:
        logger.error(str(exc))
        return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
