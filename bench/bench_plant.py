#!/usr/bin/env python3
"""Benchmark of the plant core: plant sim-seconds per wall-second at 1 kHz, dynamics
evaluations per second, numba import/compile times, and a profile of where the time goes.

Run alone (not under pytest):  python bench/bench_plant.py [--seconds 5]
Writes/merges keys into results/bench/bench.json: plant_rtf, plant_rtf_with_sensors,
plant_rtf_pure_python, dynamics_evals_per_s, us_per_step, numba_*_s, plant_profile.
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


def _sub(code: str, env_extra: dict) -> str:
    env = dict(os.environ, **env_extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src/rrr3_model"), str(ROOT / "src/rrr3_sim")])
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, timeout=600).stdout.strip().splitlines()[-1]


def main() -> None:
    """Measure (module docstring) and merge the keys into --out."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per measurement")
    ap.add_argument("--out", default=str(ROOT / "results/bench/bench.json"))
    args = ap.parse_args()
    out: dict[str, Any] = {}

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
