#!/usr/bin/env python3
"""Benchmark: the highest control rate the real-time cell holds, beside the machine's floor at
the same rates (``max_sustained_rate_hz``).

For each rate of ``--rates`` (default 1000, 500, 250, 200, 100 Hz), highest first: the cell as
``cell_processes`` with ``timing:=realtime``, ``control_rate_hz:=<rate>`` (the plant still at
its own 1 kHz step under a zero-order hold of the command: a sampled-data run, rrr3_sim
control_rate), no recorder (``record:=false``), ``realtime_priority:=40`` (the real-time
benchmarks' SCHED_FIFO: simulator and controller at 40, trajectory 39), ``--seconds`` of
simulation; its missed fraction is the simulator's ``missed_commands / samples`` (commands
expected: one per control period). Then the floor at that rate: bench_round_trip's ping / echo
under the same SCHED_FIFO 40 / 40 (``--listeners`` passive readers at 38, default 0: the cell
runs without a recorder), the ping ticking at the rate. A rate holds when it misses less than
``--bound`` (0.1 %). The search stops below the first rate both hold (``--all``: every rate).
Both run in the DDS domain of this invocation (run it under rrr3_bringup.isolation), each
process in a group of its own; only the groups started here are killed.

    python -m rrr3_bringup.isolation python bench/bench_sustained_rate.py [--seconds 5]
        [--rates 1000,500,250,200,100] [--mode flrac_afc] [--all] [--no-write]

Merges keys into results/bench/bench.json: max_sustained_rate_hz (the cell's; null when no rate
held), max_sustained_rate_floor_hz (the floor's, null when none of the rates tried held),
sustained_rate_runs (per rate: the cell's missed fraction, samples, missed commands, RTF,
lateness p99 [ms] and deadline misses; the floor's missed fraction and p99 tick lateness) and
sustained_rate_meta (seconds, bound, mode, scheduling, load average before and after, cpus).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_round_trip  # noqa: E402  (bench/ is not a package)
from bench_cell_vs_floor import run_cell_processes  # noqa: E402
from bench_results import merge_bench_keys  # noqa: E402  (tools/ is not a package)
from ros2run import find_executable  # noqa: E402

REALTIME_PRIORITY = bench_round_trip.REALTIME_PRIORITY
RATES_HZ = (1000.0, 500.0, 250.0, 200.0, 100.0)
BOUND = 0.001    # a rate holds below this missed fraction


def run_cell(seconds: float, rate_hz: float, mode: str, folder: Path) -> dict:
    """One realtime ``cell_processes`` run at ``rate_hz`` without the recorder: run.json's
    simulator counters. RuntimeError when it does not end within its bound or has none."""
    out = folder / f"cell_{rate_hz:g}"
    cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
           "-p", f"duration:={seconds}", "-p", "timing:=realtime", "-p", f"mode:={mode}",
           "-p", f"control_rate_hz:={float(rate_hz)}", "-p", "record:=false",
           "-p", f"realtime_priority:={REALTIME_PRIORITY}", "-p", f"output_dir:={out}"]
    rc, run = run_cell_processes(cmd, {**os.environ, "PYTHONUNBUFFERED": "1"},
                                 folder / f"cell_{rate_hz:g}.log", out, seconds)
    sim = run.get("simulator") or {}
    if not sim.get("samples"):
        raise RuntimeError(f"cell_processes (exit {rc}): no simulator counters: {run}")
    return {**sim, "exit_code": rc, "ok": run["ok"],
            "scheduling": {n: c["scheduling"] for n, c in run["children"].items()}}


def cell_row(cell: dict) -> dict:
    """What sustained_rate_runs keeps of a cell run."""
    return {"missed_fraction": cell["missed_commands"] / cell["samples"],
            "samples": cell["samples"], "missed_commands": cell["missed_commands"],
            "rtf": cell["real_time_factor"], "lateness_p99_ms": cell["lateness_p99_ms"],
            "deadline_misses": cell["deadline_misses"], "exit_code": cell["exit_code"],
            "error": cell.get("error")}


def highest(rows: dict, side: str, bound: float) -> float | None:
    """The highest rate of ``rows`` (rate -> {side: {missed_fraction...}}) whose ``side`` missed
    less than ``bound``; None when none did."""
    held = [r for r, row in rows.items() if side in row and row[side]["exit_code"] == 0
            and row[side]["missed_fraction"] < bound]
    return max(held) if held else None


def main(argv=None) -> int:
    """The rates, highest first (module docstring); print and merge the keys."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # the finally blocks kill children
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds of each run")
    ap.add_argument("--rates", default=",".join(f"{r:g}" for r in RATES_HZ),
                    help="control rates [Hz], each a whole divisor of the plant's 1 kHz")
    ap.add_argument("--mode", default="flrac_afc")
    ap.add_argument("--listeners", type=int, default=0, help="the floor's passive readers")
    ap.add_argument("--bound", type=float, default=BOUND, help="missed fraction that holds")
    ap.add_argument("--all", action="store_true", help="every rate, not only down to a hold")
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    rates = sorted((float(r) for r in a.rates.split(",") if r.strip()), reverse=True)
    load0 = os.getloadavg()
    t0 = time.monotonic()
    rows: dict[float, dict] = {}
    with tempfile.TemporaryDirectory(prefix="rrr3_sustained_rate_") as tmp:
        for rate in rates:
            row = rows.setdefault(rate, {})
            cell = run_cell(a.seconds, rate, a.mode, Path(tmp))
            row["cell"] = cell_row(cell)
            row.setdefault("scheduling", cell["scheduling"])
            floor = bench_round_trip.run_variant(a.seconds, fifo=True, listeners=a.listeners,
                                                 step_s=1.0 / rate)
            row["floor"] = {"missed_fraction": floor["missed_fraction"],
                            "late_p99_ms": floor["late_p99_ms"],
                            "rtt_p99_ms": floor["rtt_p99_ms"], "exit_code": 0}
            print(f"bench_sustained_rate {rate:g} Hz: cell {json.dumps(row['cell'])}; floor "
                  f"{json.dumps(row['floor'])}", flush=True)
            if not a.all and highest({rate: row}, "cell", a.bound) is not None \
                    and highest({rate: row}, "floor", a.bound) is not None:
                break
    keys = {"max_sustained_rate_hz": highest(rows, "cell", a.bound),
            "max_sustained_rate_floor_hz": highest(rows, "floor", a.bound),
            "sustained_rate_runs": {f"{r:g}": {k: v for k, v in row.items() if k != "scheduling"}
                                    for r, row in rows.items()},
            "sustained_rate_meta": {"seconds": a.seconds, "bound": a.bound, "mode": a.mode,
                                    "rates_hz": rates, "floor_listeners": a.listeners,
                                    "realtime_priority": REALTIME_PRIORITY,
                                    "cell_scheduling": next(iter(rows.values()))["scheduling"]
                                    if rows else None,
                                    "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                                    "wall_s": round(time.monotonic() - t0, 1),
                                    "cpus": os.cpu_count()}}
    print(json.dumps(keys, indent=1))
    if not a.no_write:
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
