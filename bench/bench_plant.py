#!/usr/bin/env python3
"""Benchmark of the plant core: plant sim-seconds per wall-second at 1 kHz, dynamics
evaluations per second, numba import/compile times, and a profile of where the time goes.

Run alone (not under pytest):  python bench/bench_plant.py [--seconds 5] [--baseline REV]
Writes/merges keys into results/bench/bench.json: plant_rtf, plant_rtf_with_sensors,
plant_rtf_pure_python, dynamics_evals_per_s, us_per_step, numba_*_s, plant_profile, and the
simulator's per-step work as its node runs it, ``Plant.step`` then ``Plant.sensors``, in process
CPU time: plant_step_sensors_cpu_us (no disturbance) and plant_step_sensors_cpu_us_harmonic (the
harmonic disturbance of the closed loop's benchmarks), each the best of 5 batches of 1000 steps,
measured in an interpreter of its own on the tree's src/ packages; with --baseline REV the same
for that git revision's tree (``_baseline`` keys), the trees alternating over 3 rounds (best
kept). tools/bench_report.py relates these to the floor's CPU per step (bench_round_trip).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for sub in ("src/rrr3_model", "src/rrr3_sim"):
    if str(ROOT / sub) not in sys.path:
        sys.path.insert(0, str(ROOT / sub))
sys.path.insert(0, str(ROOT / "tools"))
from bench_results import export_tree  # noqa: E402  (tools/ is not a package)

_COMPILE = r"""
import time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import numpy as np
from rrr3_sim.plant import Plant
pl = Plant()
pl.reset(pl.state.pose, [0.01, 0.02, 0.05])
pl.step(np.zeros(3)); pl.sensors()
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""

_PURE = r"""
import time, numpy as np
from rrr3_sim.plant import Plant
pl = Plant(); pl.reset(pl.state.pose, [0.01, 0.02, 0.05])
t0 = time.perf_counter()
for _ in range(200):
    pl.step(np.zeros(3))
print(0.2 / (time.perf_counter() - t0))
"""


_CPU = r"""
import json, time
import numpy as np
from rrr3_sim.plant import Plant, load_plant_config
out = {}
for key, dist in (("plant_step_sensors_cpu_us", None),
                  ("plant_step_sensors_cpu_us_harmonic",
                   {"model": "harmonic", "joint": 1, "amplitude": 20.0, "omega": 50.0})):
    kw = {} if dist is None else {"disturbance": dist}
    pl = Plant(load_plant_config(**kw))
    pose, v0 = pl.state.pose, np.array([0.01, 0.02, 0.05])
    z = np.zeros(3)
    best = float("inf")
    for batch in range(6):                       # the first: a warm-up (compilation)
        pl.reset(pose, v0)
        c0 = time.process_time()
        for _ in range(1000):
            pl.step(z)
            pl.sensors()
        if batch:
            best = min(best, 1e3 * (time.process_time() - c0))
    out[key] = round(best, 2)
print(json.dumps(out))
"""


def _tree_cpu(src: Path) -> dict:
    """plant_step_sensors_cpu_us(_harmonic) of the tree whose src/ is ``src`` (module
    docstring), in an interpreter of its own."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(src / "rrr3_model"), str(src / "rrr3_sim"),
                                         env.get("PYTHONPATH", "")])
    res = subprocess.run([sys.executable, "-c", _CPU], env=env, capture_output=True, text=True,
                         timeout=900)
    if res.returncode != 0:
        raise RuntimeError(f"plant CPU measurement in {src} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _cpu_keys(baseline: str) -> dict[str, Any]:
    """The per-step CPU keys of the working tree (and of ``baseline``: alternating rounds)."""
    with tempfile.TemporaryDirectory() as tmp:
        base = export_tree(baseline, Path(tmp) / "baseline") if baseline else None
        nows, bases = [], []
        for _ in range(3 if base is not None else 1):
            nows.append(_tree_cpu(ROOT / "src"))
            if base is not None:
                bases.append(_tree_cpu(base))
    out: dict[str, Any] = {k: min(r[k] for r in nows) for k in nows[0]}
    for k in (bases[0] if bases else {}):
        out[k + "_baseline"] = min(r[k] for r in bases)
    out["plant_cpu_bench_meta"] = {"baseline": baseline or None, "rounds": len(nows),
                                   "loadavg_1min_end": round(os.getloadavg()[0], 2),
                                   "cpus": os.cpu_count()}
    return out


def _sub(code: str, env_extra: dict) -> str:
    env = dict(os.environ, **env_extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src/rrr3_model"), str(ROOT / "src/rrr3_sim")])
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, timeout=600).stdout.strip().splitlines()[-1]


def main() -> None:
    """Measure (module docstring) and merge the keys into --out."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per measurement")
    ap.add_argument("--baseline", default="",
                    help="git revision whose tree's per-step CPU to measure beside this one's")
    ap.add_argument("--out", default=str(ROOT / "results/bench/bench.json"))
    args = ap.parse_args()
    out: dict[str, Any] = _cpu_keys(args.baseline)

    # numba: import time, compile time with an empty cache (cold) and with the cache filled
    with tempfile.TemporaryDirectory() as cache:
        cold = [float(v) for v in _sub(_COMPILE, {"NUMBA_CACHE_DIR": cache}).split()]
        warm = [float(v) for v in _sub(_COMPILE, {"NUMBA_CACHE_DIR": cache}).split()]
    out["numba_import_s"] = round(warm[0], 3)
    out["numba_compile_cold_s"] = round(cold[1], 3)
    out["numba_load_cached_s"] = round(warm[1], 3)
    out["plant_rtf_pure_python"] = round(float(_sub(_PURE, {"RRR3_NO_JIT": "1"})), 3)

    import numpy as np

    from rrr3_model import closed_form as cf
    from rrr3_model.jit import JIT_ENABLED
    from rrr3_sim.plant import Plant

    pl = Plant()
    n = int(round(args.seconds / pl.config.dt))
    v0 = [0.01, 0.02, 0.05]
    zero = np.zeros(3)

    def run(with_sensors: bool, plant: Plant) -> float:
        plant.reset(plant.state.pose * 0 + np.asarray(Plant().state.pose), v0)
        t0 = time.perf_counter()
        for _ in range(n):
            plant.step(zero)
            if with_sensors:
                plant.sensors()
        return time.perf_counter() - t0

    run(False, pl)                                         # warm-up (compilation)
    best = min(run(False, pl) for _ in range(3))
    best_s = min(run(True, pl) for _ in range(3))
    pl_h = Plant(disturbance={"model": "harmonic", "joint": 1, "amplitude": 2.0, "omega": 50.0})
    best_h = min(run(True, pl_h) for _ in range(2))
    out["jit_enabled"] = bool(JIT_ENABLED)
    out["plant_rtf"] = round(args.seconds / best, 2)
    out["plant_rtf_with_sensors"] = round(args.seconds / best_s, 2)
    out["plant_rtf_with_sensors_harmonic"] = round(args.seconds / best_h, 2)
    out["us_per_step"] = round(1e6 * best / n, 2)

    # raw dynamics evaluations (state_derivative) called from Python, and inside the RK4 kernel
    s = np.array([*Plant().state.pose, *v0])
    ds, th = np.empty(6), np.empty(3)
    p = cf.pack_params(pl.robot)
    m = 20000
    t0 = time.perf_counter()
    for _ in range(m):
        cf.state_derivative(s, zero, p, ds, th)
    out["dynamics_evals_per_s_python_call"] = round(m / (time.perf_counter() - t0))
    from rrr3_sim.integrators import rk4_step
    dist = np.zeros((100, 3, 3))
    so, sd = np.empty(6), np.empty(6)
    rk4_step(s, zero, dist, 1e-5, 100, p, so, sd, th)
    t0 = time.perf_counter()
    for _ in range(200):
        rk4_step(s, zero, dist, 1e-5, 100, p, so, sd, th)
    out["dynamics_evals_per_s"] = round(200 * 401 / (time.perf_counter() - t0))

    # profile of the simulator's loop (step + sensors)
    prof = cProfile.Profile()
    pl.reset(np.asarray(Plant().state.pose), v0)
    prof.enable()
    for _ in range(2000):
        pl.step(zero)
        pl.sensors()
    prof.disable()
    buf = io.StringIO()
    st: Any = pstats.Stats(prof, stream=buf).sort_stats("tottime")  # .stats: not in typeshed
    total = sum(v[2] for v in st.stats.values())
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:8]
    out["plant_profile"] = [
        {"function": f"{Path(k[0]).name}:{k[1]}:{k[2]}", "tottime_share": round(v[2] / total, 3),
         "us_per_step": round(1e6 * v[2] / 2000, 2)} for k, v in rows]

    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(out)
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
