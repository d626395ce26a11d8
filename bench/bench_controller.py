#!/usr/bin/env python3
"""Benchmark of the controller core (graph_rtf budget): microseconds per
``Controller.update`` for every mode and the ROS-free closed loop's real-time factor per mode,
for the working tree and, on request (--baseline REV), in the same run for a baseline revision, plus
how far the two trees' closed-loop torques differ.

Run alone (not under pytest):  python bench/bench_controller.py [--seconds 5] [--baseline REV]
Writes/merges keys into results/bench/bench.json: controller_update_us (_min, _cpu variants),
controller_update_us_baseline (and _cpu), closed_loop_rtf_by_mode (the fast engine,
rrr3_study.fast_loop; best of 3 after a warm-up that compiles or loads it),
closed_loop_cpu_rtf_by_mode (process CPU time), closed_loop_rtf_by_mode_reference (and _cpu: the
reference engine, one run), closed_loop_fast_vs_reference_max_torque_diff_nm,
closed_loop_rtf_by_mode_baseline, closed_loop_max_torque_diff_nm, controller_bench_meta.

Each tree is measured in its own interpreter (PYTHONPATH = that tree's src/ packages); the
baseline tree is exported with ``git archive``. With --rounds N (default 3 with a baseline) the
trees are measured N times each, alternating, and the best per mode is kept. update_us is the median
over 7 batches of the mean wall time per update (update_cpu_us: process CPU time, less sensitive to
other load), replaying sensor samples recorded from a closed loop (after a warm-up that compiles the
kernels). The machine is shared: the load average is recorded with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from bench_results import better, export_tree  # noqa: E402  (tools/ is not a package)

PACKAGES = ("rrr3_model", "rrr3_common", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
            "rrr3_bringup")
MODES = ("rac", "flrac", "flrac_afc", "rac_afc", "flrac_aafc", "rac_aafc")

_MEASURE = r"""
import json, statistics, sys, time
import numpy as np
from rrr3_model.model import Rrr3Model
from rrr3_control.controllers import ActuatorSample, load_controller_config, make_controller
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
from rrr3_sim.plant import Plant, load_plant_config
from rrr3_study.closed_loop import HARMONIC, run_closed_loop
from rrr3_study.scenario import make_scenario
import inspect
# the engines of run_closed_loop (a tree before the compiled loop has none: "")
ENGINES = (("reference", "fast") if "engine" in inspect.signature(run_closed_loop).parameters
           else ("",))

modes, n_updates, seconds, trace_path = json.loads(sys.argv[1])
model = Rrr3Model()
cfg = load_controller_config()
traj = ButterflyTrajectory(load_trajectory_params(robot_params=model.params))
out = {"update_us": {}, "rtf": {}}
torques = {}
for mode in modes:
    ctl = make_controller(mode, model, cfg)
    plant = Plant(load_plant_config(dt=cfg.control_period, disturbance=dict(HARMONIC)))
    sp = traj.setpoint(0.0)
    plant.reset(sp.pose, sp.velocity)
    ctl.reset()
    samples = []
    for k in range(n_updates):                    # record a closed loop's inputs
        t = k * cfg.control_period
        s = plant.sensors()
        sample = ActuatorSample(s.joint_position, s.joint_velocity, s.joint_acceleration,
                                s.joint_effort)
        ref = traj.setpoint(t)
        plant.step(ctl.update(t, sample, ref).torque)
        samples.append((t, sample, ref))
    batches, cpu = [], []
    for _ in range(7):                            # replay them
        ctl.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        for t, sample, ref in samples:
            ctl.update(t, sample, ref)
        batches.append(1e6 * (time.perf_counter() - t0) / len(samples))
        cpu.append(1e6 * (time.process_time() - c0) / len(samples))
    out["update_us"][mode] = round(statistics.median(batches), 1)
    out.setdefault("update_us_min", {})[mode] = round(min(batches), 1)
    out.setdefault("update_cpu_us", {})[mode] = round(statistics.median(cpu), 1)
    sc = make_scenario(mode=mode, disturbance=dict(HARMONIC), duration=seconds)
    warm = make_scenario(mode=mode, disturbance=dict(HARMONIC), duration=0.05)
    for engine in ENGINES:                        # warm-up (the fast engine compiles or loads)
        run_closed_loop(warm, **({"engine": engine} if engine else {}))
    for engine in ENGINES:
        kw = {"engine": engine} if engine else {}
        walls, cpus = [], []
        for _ in range(3 if engine == "fast" else 1):
            t0, c0 = time.perf_counter(), time.process_time()
            trace, _ = run_closed_loop(sc, **kw)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        key = "rtf" if engine in ("fast", "") else "rtf_reference"
        out.setdefault(key, {})[mode] = round(seconds / min(walls), 3)
        out.setdefault(key + "_cpu", {})[mode] = round(seconds / min(cpus), 3)
        torques[mode if key == "rtf" else mode + "/reference"] = trace.torque
np.savez(trace_path, **torques)
print(json.dumps(out))
"""


def _measure(src: Path, args, trace_path: Path) -> dict:
    env = dict(os.environ)
    # the tree's packages first; then the environment's path (the built workspace), whose
    # installed metadata holds the entry points of the controller registry (rrr3_control.registry:
    # a source tree has none), naming modules that the tree's packages provide
    env["PYTHONPATH"] = os.pathsep.join([str(src / p) for p in PACKAGES]
                                        + [os.environ.get("PYTHONPATH", "")])
    payload = json.dumps([list(MODES), args.updates, args.seconds, str(trace_path)])
    res = subprocess.run([sys.executable, "-c", _MEASURE, payload], env=env, capture_output=True,
                         text=True, timeout=1800)
    if res.returncode != 0:
        raise RuntimeError(f"measurement in {src} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _best(results: list) -> dict:
    """Per mode, the best of several measurements of one tree: the largest real-time factors, the
    smallest update times (each key of ``_measure``'s result on its own)."""
    best: dict = {}
    for key in results[0]:
        pick = better(key)
        best[key] = {m: pick(r[key][m] for r in results) for m in results[0][key]}
    return best


def main() -> None:
    """Measure (module docstring) and merge the keys into --out."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0,
                    help="simulated seconds of each closed loop")
    ap.add_argument("--updates", type=int, default=1000, help="updates per timing batch")
    ap.add_argument("--baseline", default="",
                    help="git revision to compare with (its API must match this script's); "
                         "default: none")
    ap.add_argument("--rounds", type=int, default=0,
                    help="measurements of each tree, alternating (the best per mode is kept: the "
                         "machine's speed drifts by tens of percent over minutes, and alternating "
                         "rounds see the same drift); default 3 with --baseline, else 1")
    ap.add_argument("--out", default=str(ROOT / "results/bench/bench.json"))
    args = ap.parse_args()
    rounds = args.rounds or (3 if args.baseline else 1)
    import numpy as np

    out = {}
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        base_src = export_tree(args.baseline, tmp / "baseline") if args.baseline else None
        nows, bases = [], []
        for _ in range(rounds):  # alternating, so that both trees see the machine's drift
            nows.append(_measure(ROOT / "src", args, tmp / "now.npz"))
            if base_src is not None:
                bases.append(_measure(base_src, args, tmp / "base.npz"))
        now = _best(nows)
        out["controller_update_us"] = now["update_us"]
        out["controller_update_us_min"] = now["update_us_min"]
        out["controller_update_cpu_us"] = now["update_cpu_us"]
        out["closed_loop_rtf_by_mode"] = now["rtf"]  # the fast engine
        out["closed_loop_cpu_rtf_by_mode"] = now["rtf_cpu"]
        out["closed_loop_rtf_by_mode_reference"] = now.get("rtf_reference")
        out["closed_loop_cpu_rtf_by_mode_reference"] = now.get("rtf_reference_cpu")
        a = np.load(tmp / "now.npz")
        out["closed_loop_fast_vs_reference_max_torque_diff_nm"] = {
            m: float(np.max(np.abs(a[m] - a[m + "/reference"]))) for m in MODES
            if m + "/reference" in a.files}
        if args.baseline:
            base = _best(bases)
            out["controller_update_us_baseline"] = base["update_us"]
            out["controller_update_cpu_us_baseline"] = base.get("update_cpu_us")
            out["closed_loop_rtf_by_mode_baseline"] = base["rtf"]
            a, b = np.load(tmp / "now.npz"), np.load(tmp / "base.npz")
            out["closed_loop_max_torque_diff_nm"] = {m: float(np.max(np.abs(a[m] - b[m])))
                                                     for m in MODES}
    out["controller_bench_meta"] = {
        "baseline": args.baseline or None, "seconds": args.seconds, "updates": args.updates,
        "rounds": rounds,
        "disturbance": "harmonic 20 sin(50 t) N m on joint 1",
        "loadavg_1min_start_end": [round(load0[0], 2), round(os.getloadavg()[0], 2)],
        "cpus": os.cpu_count(),
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(out)
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
