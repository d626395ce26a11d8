#!/usr/bin/env python3
"""Benchmark: the real-time cell with its recorder at 1 kHz against the machine's floor, measured
one after the other in one invocation.

The floor: bench_round_trip's ``fifo_listener`` variant (ping / echo / one listener, the
recorder's stand-in, under SCHED_FIFO 40 / 40 / 38). The cell: ``cell_processes`` with
``timing:=realtime``, dt 1 ms (the default), the recorder (``output_dir``), ``mode`` (default
flrac_afc) and ``realtime_priority:=40``, the same scheduling (simulator and controller at 40,
trajectory 39, recorder 38: rrr3_bringup.scheduling). Both in the DDS domain of this invocation
(run it under rrr3_bringup.isolation), each process in a process group of its own, every wait
bounded; only the groups this benchmark started are killed.

    python -m rrr3_bringup.isolation python bench/bench_cell_vs_floor.py [--seconds 10]
        [--mode flrac_afc] [--no-write]

Merges keys into results/bench/bench.json: cell_vs_floor_cell_missed_fraction, _cell_rtf,
_cell_lateness_p99_ms (the simulator's step lateness), _floor_missed_fraction,
_floor_late_p99_ms (the ping's tick lateness), the verdicts _missed_ok (cell missed <= 2 x floor
+ 0.2 percentage points), _rtf_ok (RTF 1.00 +/- 0.01), _p99_ok (cell p99 <= floor p99 + 0.2 ms),
each beside the bound it was judged against (_missed_bound, _p99_bound_ms), _machine_limit (when
the floor itself misses more than 5 %: by how much, else null) and cell_vs_floor_meta (seconds,
mode, load average before and after, cpus).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_round_trip  # noqa: E402  (bench/ is not a package)
from bench_results import merge_bench_keys  # noqa: E402  (tools/ is not a package)
from ros2run import find_executable  # noqa: E402

REALTIME_PRIORITY = bench_round_trip.REALTIME_PRIORITY
START_S = 90.0   # bound on the cell's start-up and teardown on top of the run
#: the targets: missed <= MISSED_FACTOR x floor + MISSED_MARGIN; |RTF - 1| <= RTF_TOL;
#: p99 <= floor p99 + P99_MARGIN_MS; the floor missing more than MACHINE_LIMIT: the machine is
MISSED_FACTOR, MISSED_MARGIN, RTF_TOL, P99_MARGIN_MS, MACHINE_LIMIT = 2.0, 0.002, 0.01, 0.2, 0.05


def run_cell(seconds: float, mode: str, folder: Path) -> dict:
    """One ``cell_processes`` run with the recorder; run.json's simulator counters. Raises
    RuntimeError when it does not end within its bound or has no counters."""
    out = folder / "run"
    cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
           "-p", f"duration:={seconds}", "-p", "timing:=realtime", "-p", f"mode:={mode}",
           "-p", f"realtime_priority:={REALTIME_PRIORITY}", "-p", f"output_dir:={out}"]
    with open(folder / "cell_processes.log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            rc = proc.wait(timeout=START_S + 2.0 * seconds)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)  # it forwards, stops its children, writes run.json
            try:
                rc = proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                bench_round_trip._kill_group(proc)
                proc.wait(timeout=10.0)
                raise RuntimeError(f"cell_processes did not end; log in {folder}") from None
    run_file = out / "run.json"
    if not run_file.is_file():
        raise RuntimeError(f"cell_processes (exit {rc}) wrote no run.json: "
                           f"{(folder / 'cell_processes.log').read_text()[-2000:]}")
    run = json.loads(run_file.read_text())
    sim = run.get("simulator") or {}
    if not sim.get("steps"):
        raise RuntimeError(f"cell_processes (exit {rc}): no simulator counters: {run}")
    return {**sim, "exit_code": rc, "ok": run["ok"],
            "scheduling": {n: c["scheduling"] for n, c in run["children"].items()}}


def verdicts(cell: dict, floor: dict) -> dict:
    """The keys (module docstring) of one cell run and one floor run."""
    missed = cell["missed_commands"] / cell["steps"]
    f_missed, f_p99 = floor["missed_fraction"], floor["late_p99_ms"]
    missed_bound = MISSED_FACTOR * f_missed + MISSED_MARGIN
    p99_bound = f_p99 + P99_MARGIN_MS
    p99 = cell["lateness_p99_ms"]
    limit = None
    if f_missed > MACHINE_LIMIT:
        limit = (f"the machine is the limit: the floor misses {100 * f_missed:.2f} %, "
                 f"{100 * (f_missed - MACHINE_LIMIT):.2f} percentage points over 5 %")
    return {"cell_vs_floor_cell_missed_fraction": missed,
            "cell_vs_floor_cell_rtf": cell["real_time_factor"],
            "cell_vs_floor_cell_lateness_p99_ms": p99,
            "cell_vs_floor_floor_missed_fraction": f_missed,
            "cell_vs_floor_floor_late_p99_ms": f_p99,
            "cell_vs_floor_missed_bound": missed_bound,
            "cell_vs_floor_missed_ok": missed <= missed_bound,
            "cell_vs_floor_rtf_ok": abs(cell["real_time_factor"] - 1.0) <= RTF_TOL,
            "cell_vs_floor_p99_bound_ms": p99_bound,
            "cell_vs_floor_p99_ok": p99 is not None and p99 <= p99_bound,
            "cell_vs_floor_machine_limit": limit}


def main(argv=None) -> int:
    """Floor, then cell; print and merge the keys."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # the finally blocks kill children
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds of each, at 1 kHz")
    ap.add_argument("--mode", default="flrac_afc")
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    t0 = time.monotonic()
    floor = bench_round_trip.run_variant(a.seconds, fifo=True, listeners=1)
    print(f"bench_cell_vs_floor floor (fifo_listener): {json.dumps(floor)}", flush=True)
    with tempfile.TemporaryDirectory(prefix="rrr3_cell_vs_floor_") as tmp:
        cell = run_cell(a.seconds, a.mode, Path(tmp))
    print(f"bench_cell_vs_floor cell: {json.dumps(cell)}", flush=True)
    keys = verdicts(cell, floor)
    keys["cell_vs_floor_meta"] = {"seconds": a.seconds, "mode": a.mode,
                                  "floor_variant": "fifo_listener",
                                  "realtime_priority": REALTIME_PRIORITY,
                                  "cell_scheduling": cell["scheduling"],
                                  "cell_exit_code": cell["exit_code"],
                                  "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                                  "wall_s": round(time.monotonic() - t0, 1),
                                  "cpus": os.cpu_count()}
    print(json.dumps(keys, indent=1))
    if not a.no_write:
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
