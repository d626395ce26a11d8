"""Speed of the ROS-free closed loop and of the whole ROS graph in one process (not a test).

Merges into results/bench/bench.json:
  closed_loop_rtf            {mode: real-time factor} ROS-free (closed_loop.run_closed_loop), 1 kHz,
                             the reference engine (the graph's nodes run the same classes)
  closed_loop_step_us        {mode: wall time per control step [us]}
  graph_rtf                  the graph in lockstep, 1 kHz, one process, no recorder: EventsExecutor,
                             state/setpoint/command every step, the recorder-only topics (clock,
                             ground truth, disturbance, statuses) every 10th step ("events_lean")
  graph_step_us              wall time per step of that graph [us]
  ros_roundtrip_us_per_step  graph_step_us - closed_loop_step_us (flrac_afc): what ROS costs a step
  graph_variants             {name: {rtf, step_us, ros_us_per_step, ...}} executor x decimation
  viewer_outputs_us_per_step events_lean - events_lean_no_viewers step time: what the markers,
                             platform pose and diagnostics (default rates) cost a step [us]
                             (single_threaded = SingleThreadedExecutor with every topic every step)
Scenario: flrac_afc with the harmonic disturbance (the demo), BENCH_DURATION s (default 2).
Machine load matters (2 cores shared): figures are the minimum of BENCH_REPEATS interleaved runs
(default 3).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

from rrr3_bringup.cell import run_cell
from rrr3_study.closed_loop import HARMONIC, run_closed_loop
from rrr3_study.scenario import make_scenario

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "bench" / "bench.json"
DURATION = float(os.environ.get("BENCH_DURATION", "2.0"))
REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
MODES = ("rac", "flrac", "flrac_afc", "rac_afc")

#: lean: only what lockstep needs every step (state, setpoint, command); clock, ground truth,
#: disturbance and statuses every 10th step (the trajectory's 50 ms lookahead covers the clock gaps)
LEAN_SIM = {"clock_decimation": 10, "platform_decimation": 10, "disturbance_decimation": 10,
            "joint_state_decimation": 100, "status_decimation": 100}
LEAN_CTL = {"status_decimation": 10}
VARIANTS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "single_threaded": ("single_threaded", {}, {}),
    "events": ("events", {}, {}),
    "single_threaded_lean": ("single_threaded", LEAN_SIM, LEAN_CTL),
    "events_lean": ("events", LEAN_SIM, LEAN_CTL),
    # the same without the standard-type outputs for viewers (markers, platform pose,
    # diagnostics); the difference is what they cost a step
    "events_lean_no_viewers": ("events", {**LEAN_SIM, "marker_rate": 0.0, "diagnostics_rate": 0.0},
                               {**LEAN_CTL, "diagnostics_rate": 0.0}),
}


def _closed_loop_wall(mode: str) -> float:
    sc = make_scenario(mode=mode, disturbance=dict(HARMONIC), duration=DURATION)
    t0 = time.perf_counter()
    run_closed_loop(sc, engine="reference")
    return time.perf_counter() - t0


def main() -> int:
    """Measure (module docstring), merge the keys into results/bench/bench.json; 0."""
    run_closed_loop(make_scenario(mode="flrac_afc", duration=0.05))  # JIT warm-up
    n = int(round(DURATION / 1e-3))
    sc = make_scenario(mode="flrac_afc", disturbance=dict(HARMONIC), duration=DURATION,
                       name="bench")
    walls: dict[str, list[float]] = {m: [] for m in MODES}
    gwalls: dict[str, list[float]] = {name: [] for name in VARIANTS}
    # interleaved repeats, minimum taken: the machine is shared, the least disturbed run is the
    # best estimate of the cost itself, and neighbours see the same load
    for _ in range(REPEATS):
        for m in MODES:
            walls[m].append(_closed_loop_wall(m))
        for name, (executor, sim_p, ctl_p) in VARIANTS.items():
            r = run_cell(sc, executor=executor, simulator_parameters=sim_p,
                         controller_parameters=ctl_p)
            assert r.steps == n
            gwalls[name].append(r.wall_s)
    closed = {m: min(w) for m, w in walls.items()}
    closed_step_us = {m: 1e6 * w / n for m, w in closed.items()}
    variants: dict[str, dict[str, Any]] = {}
    for name, (executor, sim_p, ctl_p) in VARIANTS.items():
        w = min(gwalls[name])
        step_us = 1e6 * w / n
        variants[name] = {"executor": executor, "simulator_parameters": sim_p,
                          "controller_parameters": ctl_p,
                          "rtf": DURATION / w, "step_us": step_us,
                          "ros_us_per_step": step_us - closed_step_us["flrac_afc"],
                          "walls_s": gwalls[name]}
        print(f"graph {name:22s} RTF {DURATION / w:5.2f}  {step_us:7.0f} us/step  "
              f"(ROS {step_us - closed_step_us['flrac_afc']:6.0f} us/step)", flush=True)
    for m in MODES:
        print(f"closed loop {m:10s} RTF {DURATION / closed[m]:5.2f}  "
              f"{closed_step_us[m]:7.0f} us/step", flush=True)
    default = variants["events_lean"]
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.update({
        "closed_loop_rtf": {m: DURATION / w for m, w in closed.items()},
        "closed_loop_step_us": closed_step_us,
        "graph_rtf": default["rtf"],
        "graph_step_us": default["step_us"],
        "ros_roundtrip_us_per_step": default["ros_us_per_step"],
        "graph_variants": variants,
        "viewer_outputs_us_per_step": default["step_us"]
            - variants["events_lean_no_viewers"]["step_us"],
        "graph_bench_info": {"scenario": "flrac_afc + harmonic, lockstep, 1 kHz, no recorder",
                             "duration_s": DURATION, "repeats": REPEATS,
                             "statistic": "min of interleaved repeats",
                             "cpus": os.cpu_count(), "python": platform.python_version(),
                             "load_avg_1min": os.getloadavg()[0],
                             "time": time.strftime("%Y-%m-%dT%H:%M:%S")},
    })
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"merged into {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
