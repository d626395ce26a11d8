"""What the live view (rrr3_sim.live_view) costs the simulator's thread per step (not a test).

Merges into results/bench/bench.json:
  live_view_us_per_step          {no_client, client}: CPU time of the calling thread per step
                                 [us] (time.thread_time: what the control loop spends, not the
                                 SDK's server threads, not other processes) at the default
                                 foxglove_rate_hz (30 Hz at 1 kHz: a sample every 33 steps),
                                 the desired pose handed in at the trajectory's 30 Hz too; the
                                 harness loop's own cost subtracted
  live_view_phase_us             {phase: median CPU time of that step of the period [us]} with a
                                 client (PHASES: mechanism, pose, state, torques, joints,
                                 trails; 'desired': the step that also hands in the desired
                                 pose, step DESIRED_PHASE of the period, the tracking error;
                                 'other': the steps between)
  live_view_worst_step_p99_us    99th percentile over periods of the costliest step [us]
  live_view_every_step_us        CPU time per step at foxglove_rate_hz 1000 (every part every
                                 step) with a client [us]
The client is a separate process (the ``websockets`` library) subscribed to every channel and
reading everything. The sensors are one plant sample re-stamped (the cost does not depend on the
values). BENCH_STEPS steps per figure (default 20000).
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rrr3_common.params import load_node_settings
from rrr3_common.visualization import path_marker
from rrr3_model.params import load_robot_params
from rrr3_sim.live_view import PHASES, TOPICS, LiveView
from rrr3_sim.plant import Plant, load_plant_config
from rrr3_sim.simulator_node import JOINT_NAMES
from rrr3_sim.standard_outputs import SimulatorOutputs

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "bench" / "bench.json"
STEPS = int(os.environ.get("BENCH_STEPS", "20000"))
DT = 1e-3
DESIRED_PHASE = 10  # the step of each period at which the harness hands in a desired pose
WAIT_S = 20.0

_CLIENT = r"""
import json, sys, time
from websockets.sync.client import connect
with connect(f"ws://127.0.0.1:{sys.argv[1]}", subprotocols=["foxglove.sdk.v1"],
             max_size=None) as ws:
    chans = {}
    while len(chans) < int(sys.argv[2]):
        m = ws.recv(timeout=10)
        if isinstance(m, str) and json.loads(m)["op"] == "advertise":
            chans.update({c["id"]: c for c in json.loads(m)["channels"]})
    ws.send(json.dumps({"op": "subscribe",
                        "subscriptions": [{"id": i, "channelId": i} for i in chans]}))
    end = time.monotonic() + 600
    while time.monotonic() < end:
        try:
            ws.recv(timeout=1.0)
        except TimeoutError:
            pass
"""


class _Null:
    """The harness without a live view (its own loop cost)."""

    def step(self, s: Any, ns: int) -> None:
        pass

    def desired(self, ns: int, pose: Any) -> None:
        pass


def _setup() -> tuple[Any, SimulatorOutputs]:
    robot = load_robot_params()
    cfg = load_plant_config()
    cfg = dataclasses.replace(cfg, initial_pose=robot.home_pose)
    plant = Plant(cfg, robot)
    plant.reset(cfg.initial_pose, cfg.initial_velocity)
    st = load_node_settings("rrr3_sim", "simulator_node").defaults
    views = SimulatorOutputs(robot, JOINT_NAMES, int(st["marker_trail_length"]),
                             int(st["marker_trail_decimation"]), st)
    return plant.sensors(), views


def _live(views: SimulatorOutputs, rate: float) -> LiveView:
    return LiveView(port=0, host="127.0.0.1", rate_hz=rate, dt=DT, joint_names=JOINT_NAMES,
                    joint_rates=views.joint_rates, scene=views.mechanism, path=path_marker,
                    trail_length=100, trail_decimation=3)


def _measure(view: Any, s0: Any, n: int) -> np.ndarray:
    """CPU time of this thread [s] of each of n steps (and of the desired pose, every 33
    steps at step DESIRED_PHASE of the period)."""
    per = np.empty(n)
    for k in range(n):
        s = s0._replace(step=k, t=k * DT)
        ns = int(round(k * DT * 1e9))
        a = time.thread_time()
        view.step(s, ns)
        if k % 33 == DESIRED_PHASE:
            view.desired(ns, s0.pose)
        per[k] = time.thread_time() - a
    return per


def _with_client(live: LiveView, fn):
    proc = subprocess.Popen([sys.executable, "-c", _CLIENT, str(live.port), str(len(TOPICS))])
    try:
        deadline = time.monotonic() + WAIT_S
        while live.subscribed() != list(TOPICS):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the client did not subscribe within {WAIT_S} s")
            time.sleep(0.01)
        return fn()
    finally:
        proc.terminate()
        proc.wait(10)


def main() -> int:
    """Measure (module docstring), merge the keys into results/bench/bench.json; 0."""
    s0, views = _setup()
    base = float(np.mean(_measure(_Null(), s0, STEPS)))
    live = _live(views, 30.0)
    every = live.every
    no_client = float(np.mean(_measure(live, s0, STEPS))) - base
    per = _with_client(live, lambda: _measure(live, s0, STEPS))
    live.close()
    client = float(np.mean(per)) - base
    periods = per[: len(per) // every * every].reshape(-1, every)
    phase_us = {name: 1e6 * float(np.median(periods[:, p])) for name, p in PHASES.items()}
    phase_us["desired"] = 1e6 * float(np.median(periods[:, DESIRED_PHASE]))
    between = [p for p in range(every) if p not in (*PHASES.values(), DESIRED_PHASE)]
    phase_us["other"] = 1e6 * float(np.median(periods[:, between]))
    worst_p99 = 1e6 * float(np.percentile(periods.max(axis=1), 99))
    fast = _live(views, 1000.0)
    n_fast = max(1000, STEPS // 10)
    every_step = float(np.mean(_with_client(fast, lambda: _measure(fast, s0, n_fast)))) - base
    fast.close()
    print(f"live view, 30 Hz: {1e6 * no_client:.2f} us/step without a client, "
          f"{1e6 * client:.2f} us/step with one (harness {1e6 * base:.2f} us/step subtracted); "
          f"phases [us] {json.dumps({k: round(v, 1) for k, v in phase_us.items()})}; "
          f"worst step p99 {worst_p99:.0f} us; every step (1000 Hz) {1e6 * every_step:.0f} us",
          flush=True)
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.update({
        "live_view_us_per_step": {"no_client": 1e6 * no_client, "client": 1e6 * client},
        "live_view_phase_us": phase_us,
        "live_view_worst_step_p99_us": worst_p99,
        "live_view_every_step_us": 1e6 * every_step,
        "live_view_bench_info": {"steps": STEPS, "rate_hz": 30.0, "every": every,
                                 "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                 "load": os.getloadavg()[0], "python": platform.python_version()},
    })
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
