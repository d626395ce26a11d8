#!/usr/bin/env python3
"""Benchmark of the sweep: simulated seconds per wall-clock second of
``rrr3_study.sweep.run_sweep`` on a local pool of 2 processes over the fast closed loop
(rrr3_study.fast_loop), everything included (pool start, imports, numba cache load in each
worker, Parquet parts, the final table; no figures).

Run alone (not under pytest):  python bench/bench_sweep.py [--runs-per-mode 8] [--seconds 5]
    [--large-runs-per-mode 67]
Writes/merges keys into results/bench/bench.json: sweep_sim_s_per_wall_s (2 workers, fast
engine), sweep_sim_s_per_wall_s_reference (the same sweep, reference engine; only with
--reference), sweep_sim_s_per_wall_s_large (the same on a grid of 6 x 67 = 402 runs, a
"400-run grid of 5 s runs"; --large-runs-per-mode 0: not run, the key left out),
sweep_bench_meta (runs, seconds, workers,
load average, CPU count).

The grid: every mode x runs-per-mode values of the AFC's IN (0.05 .. 0.6, all stable) with the
harmonic disturbance, the path's 5 s each. The numba cache is warmed in this process first (a
0.05 s run), as after any earlier use of the installed package. The 48-run sweep (about 2 s) and
the 402-run one (about 15 s) differ by their share of the fixed costs: the pool's start, the
first pandas/pyarrow import, the final table. The large one runs second, in the same process,
so its imports are warm: it is the rate of a long sweep.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rrr3_model", "rrr3_common", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
            "rrr3_bringup")
for sub in PACKAGES:
    if str(ROOT / "src" / sub) not in sys.path:
        sys.path.insert(0, str(ROOT / "src" / sub))


def main() -> None:
    """Measure (module docstring) and merge the keys into --out."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs-per-mode", type=int, default=8, help="IN values per mode")
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--workers", type=int, default=2, help="local pool processes")
    ap.add_argument("--reference", action="store_true", help="also time the reference engine")
    ap.add_argument("--large-runs-per-mode", type=int, default=67,
                    help="IN values per mode of the large sweep (0: not run)")
    ap.add_argument("--out", default=str(ROOT / "results/bench/bench.json"))
    args = ap.parse_args()
    # the pool's workers import the packages from this tree, like this process
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT / "src" / p) for p in PACKAGES] + [os.environ.get("PYTHONPATH", "")])

    import numpy as np

    from rrr3_control.controllers import CONTROLLERS
    from rrr3_study.closed_loop import run_closed_loop
    from rrr3_study.scenario import make_scenario
    from rrr3_study.sweep import SweepSpec, run_sweep

    run_closed_loop(make_scenario(mode="rac", duration=0.05), engine="fast")  # cache warm
    inertias = [round(float(v), 4) for v in np.geomspace(0.05, 0.6, args.runs_per_mode)]
    spec = SweepSpec(
        name="bench",
        base={"disturbance": "harmonic", "duration": args.seconds},
        grid={"mode": sorted(CONTROLLERS), "controller_overrides.afc_inertia": inertias},
    )
    runs = len(CONTROLLERS) * len(inertias)
    out: dict[str, Any] = {}
    load0 = os.getloadavg()
    engines = ("fast", "reference") if args.reference else ("fast",)
    for engine in engines:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            df = run_sweep(spec, Path(tmp) / "rows", workers=args.workers, progress=False,
                           figures=False, engine=engine)
            wall = time.perf_counter() - t0
        if len(df) != runs:
            raise SystemExit(f"bench_sweep: {len(df)} rows, expected {runs}")
        sim_s = float(np.nansum(df["steps"].to_numpy(dtype=float))) * 1e-3  # dt = 1 ms
        key = "sweep_sim_s_per_wall_s" + ("" if engine == "fast" else "_reference")
        out[key] = round(sim_s / wall, 2)
        out.setdefault("sweep_bench_meta", {})[engine] = {
            "wall_s": round(wall, 2), "sim_s": round(sim_s, 2),
            "diverged": int(df["diverged"].fillna(False).astype(bool).sum()),
        }
    if args.large_runs_per_mode > 0:
        large = [round(float(v), 4) for v in np.geomspace(0.05, 0.6, args.large_runs_per_mode)]
        spec_l = SweepSpec(
            name="bench_large",
            base={"disturbance": "harmonic", "duration": args.seconds},
            grid={"mode": sorted(CONTROLLERS), "controller_overrides.afc_inertia": large},
        )
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            df = run_sweep(spec_l, Path(tmp) / "rows", workers=args.workers, progress=False,
                           figures=False, engine="fast")
            wall = time.perf_counter() - t0
        n_large = len(CONTROLLERS) * len(large)
        if len(df) != n_large:
            raise SystemExit(f"bench_sweep: {len(df)} rows, expected {n_large}")
        sim_s = float(np.nansum(df["steps"].to_numpy(dtype=float))) * 1e-3
        out["sweep_sim_s_per_wall_s_large"] = round(sim_s / wall, 2)
        out["sweep_bench_meta"]["large"] = {
            "runs": n_large, "wall_s": round(wall, 2), "sim_s": round(sim_s, 2),
            "diverged": int(df["diverged"].fillna(False).astype(bool).sum()),
        }
    out["sweep_bench_meta"].update({
        "runs": runs, "seconds_per_run": args.seconds, "workers": args.workers,
        "loadavg_1min_start_end": [round(load0[0], 2), round(os.getloadavg()[0], 2)],
        "cpus": os.cpu_count(),
    })
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(out)
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
