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
        [--mode flrac_afc] [--no-record] [--trace DIR] [--slow-rate 250] [--slow-seconds 30]
        [--no-write]

``--no-record``: the cell without its recorder (the floor keeps its listener). ``--trace DIR``: the
cell's nodes run with their loop profile and event trace (``RRR3_LOOP_PROFILE=1``,
``RRR3_LOOP_TRACE=DIR``: rrr3_common.loop_profile); the simulator's and the controller's traces
are lined up per step (``trace_breakdown``: where each command's period went, the missed ones
apart) and printed with the loop profiles' totals (the garbage collector's pauses among them);
DIR keeps the traces and the run's folder. Only the default run (the recorder, no trace) merges
its keys into bench.json.

Merges keys into results/bench/bench.json: cell_vs_floor_cell_missed_fraction, _cell_rtf,
_cell_lateness_p99_ms (the simulator's step lateness), _floor_missed_fraction,
_floor_late_p99_ms (the ping's tick lateness), the verdicts _missed_ok (cell missed <= 2 x floor
+ 0.2 percentage points), _rtf_ok (RTF 1.00 +/- 0.01), _p99_ok (cell p99 <= floor p99 + 0.2 ms),
each beside the bound it was judged against (_missed_bound, _p99_bound_ms), _machine_limit (when
the floor itself misses more than 5 %: by how much, else null), then of a run of the cell with
its recorder at ``--slow-rate`` (250 Hz) for ``--slow-seconds`` (30 s): _slow_rate_hz,
_slow_samples, _slow_missed_commands, _slow_rtf, _slow_lateness_p99_ms and _slow_ok (no command
missed, RTF 1.00 +/- 0.01), and cell_vs_floor_meta (seconds, mode, load average before and
after, cpus).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_round_trip  # noqa: E402  (bench/ is not a package)
from bench_results import merge_bench_keys  # noqa: E402  (tools/ is not a package)
from ros2run import find_executable  # noqa: E402

from rrr3_common.loop_profile import ENV as PROFILE_ENV  # noqa: E402
from rrr3_common.loop_profile import TRACE_ENV  # noqa: E402

REALTIME_PRIORITY = bench_round_trip.REALTIME_PRIORITY
START_S = 90.0   # bound on the cell's start-up and teardown on top of the run
#: the targets: missed <= MISSED_FACTOR x floor + MISSED_MARGIN; |RTF - 1| <= RTF_TOL;
#: p99 <= floor p99 + P99_MARGIN_MS; the floor missing more than MACHINE_LIMIT: the machine is
MISSED_FACTOR, MISSED_MARGIN, RTF_TOL, P99_MARGIN_MS, MACHINE_LIMIT = 2.0, 0.002, 0.01, 0.2, 0.05


def run_cell_processes(cmd: list[str], env: dict[str, str], log_path: Path, out: Path,
                       seconds: float) -> tuple[int, dict]:
    """Run the ``cell_processes`` command line ``cmd`` (its output into ``log_path``, its
    ``output_dir`` ``out``) within START_S + 2 x ``seconds``; past that SIGINT (it forwards, stops
    its children and writes run.json), then SIGKILL to its group. Returns (exit code, run.json);
    RuntimeError when it does not end or writes no run.json."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=env)
        try:
            rc = proc.wait(timeout=START_S + 2.0 * seconds)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)
            try:
                rc = proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                bench_round_trip._kill_group(proc)
                proc.wait(timeout=10.0)
                raise RuntimeError(f"cell_processes did not end; log {log_path}") from None
    run_file = out / "run.json"
    if not run_file.is_file():
        raise RuntimeError(f"cell_processes (exit {rc}) wrote no run.json: "
                           f"{log_path.read_text()[-2000:]}")
    return rc, json.loads(run_file.read_text())


def run_cell(seconds: float, mode: str, folder: Path, record: bool = True,
             trace: Path | None = None, control_rate_hz: float = 0.0) -> dict:
    """One ``cell_processes`` run (with the recorder unless not ``record``); run.json's simulator
    counters, and with ``trace`` each node's loop profile totals (``loop_profiles``). Raises
    RuntimeError when it does not end within its bound or has no counters. control_rate_hz: the
    cell's control rate (0: the plant's 1 kHz)."""
    out = folder / "run"
    cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args",
           "-p", f"duration:={seconds}", "-p", "timing:=realtime", "-p", f"mode:={mode}",
           "-p", f"realtime_priority:={REALTIME_PRIORITY}", "-p", f"output_dir:={out}",
           "-p", f"record:={'true' if record else 'false'}",
           "-p", f"control_rate_hz:={float(control_rate_hz)}"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if trace is not None:
        env.update({PROFILE_ENV: "1", TRACE_ENV: str(trace)})
    rc, run = run_cell_processes(cmd, env, folder / "cell_processes.log", out, seconds)
    sim = run.get("simulator") or {}
    if not sim.get("steps"):
        raise RuntimeError(f"cell_processes (exit {rc}): no simulator counters: {run}")
    profiles = {}
    for name in run["children"]:
        log_file = out / "logs" / f"{name}.log"
        text = log_file.read_text() if log_file.is_file() else ""
        found = re.findall(r"loop profile: (\{.*\})", text)
        if found:
            profiles[name] = json.loads(found[-1])
    return {**sim, "exit_code": rc, "ok": run["ok"],
            "scheduling": {n: c["scheduling"] for n, c in run["children"].items()},
            "loop_profiles": profiles}


def _load_trace(path: Path) -> dict:
    """One node's event trace (rrr3_common.loop_profile.EventTrace.save)."""
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _firsts(tr: dict, kind: str, topic_suffix: str) -> dict[int, float]:
    """step -> time of the first event of ``kind`` on the topic ending in ``topic_suffix``."""
    kinds = list(tr["events"])
    codes = [i for i, name in enumerate(tr["topics"]) if str(name).endswith(topic_suffix)]
    sel = (tr["kind"] == kinds.index(kind)) & np.isin(tr["topic"], codes) & (tr["step"] >= 0)
    out: dict[int, float] = {}
    for step, t in zip(tr["step"][sel].tolist(), tr["t"][sel].tolist(), strict=True):
        out.setdefault(step, t)
    return out


def _spans(tr: dict, start: str, end: str) -> np.ndarray:
    """(n, 2) [start, end] of the ``start``/``end`` event pairs of a trace."""
    kinds = list(tr["events"])
    s = tr["t"][tr["kind"] == kinds.index(start)]
    e = tr["t"][tr["kind"] == kinds.index(end)]
    n = min(len(s), len(e))
    return np.stack([s[:n], e[:n]], axis=1) if n else np.zeros((0, 2))


SEGMENTS = ("sim_late", "sim_to_publish", "to_controller", "controller", "to_simulator",
            "slack")


def trace_breakdown(sim: dict, ctl: dict, dt: float = 0.001) -> dict:
    """Where each command's period went, from the simulator's and the controller's traces.

    Per step k, on the one monotonic clock: the simulator's tick that published sample k starts
    at A_k (its due time t0 + k dt, t0 estimated as the 0.5th percentile of A_k - k dt over the
    run), publishes the sample at P_k; the controller takes it at T_k and
    publishes the command at C_k; the simulator takes that at S_k; the step k -> k + 1 starts at
    A_{k+1}. Segments [ms]: sim_late A_k - due_k, sim_to_publish P_k - A_k, to_controller T_k -
    P_k, controller C_k - T_k, to_simulator S_k - C_k, slack A_{k+1} - S_k (< 0: missed).
    Returns p50/p99 of each segment over all steps and over the missed ones, the count of missed
    steps each segment is most to blame for (the largest excess over its own median), and the
    missed steps whose period held a garbage collection of the simulator or the controller."""
    comp = _spans(sim, "compute_start", "compute_end")
    pub = _firsts(sim, "publish", "actuators/state")
    take_cmd = _firsts(sim, "take", "actuators/command")
    take_s = _firsts(ctl, "take", "actuators/state")
    pub_c = _firsts(ctl, "publish", "actuators/command")
    steps = sorted(k for k in pub if k + 1 in pub)
    if not steps or not len(comp):
        return {"steps": 0}
    starts = comp[:, 0]
    pk = np.array([pub[k] for k in steps])
    idx = np.searchsorted(starts, pk, side="right") - 1
    a = starts[np.clip(idx, 0, None)]
    ks = np.array(steps, dtype=float)
    t0 = float(np.percentile((a - ks * dt)[ks >= 2], 0.5))  # the held start and outliers aside
    nxt = np.array([pub[k + 1] for k in steps])
    a_next = starts[np.clip(np.searchsorted(starts, nxt, side="right") - 1, 0, None)]
    nan = float("nan")
    tk = np.array([take_s.get(k, nan) for k in steps])
    ck = np.array([pub_c.get(k, nan) for k in steps])
    sk = np.array([take_cmd.get(k, nan) for k in steps])
    seg = {"sim_late": a - (t0 + ks * dt), "sim_to_publish": pk - a, "to_controller": tk - pk,
           "controller": ck - tk, "to_simulator": sk - ck, "slack": a_next - sk}
    seg = {k: v * 1e3 for k, v in seg.items()}
    missed = ~(seg["slack"] >= 0.0)  # NaN (never answered) counts as missed

    def stats(v):
        v = v[np.isfinite(v)]
        if not len(v):
            return None
        return {"p50": round(float(np.percentile(v, 50)), 4),
                "p99": round(float(np.percentile(v, 99)), 4), "max": round(float(v.max()), 4)}

    med = {k: np.nanmedian(v) for k, v in seg.items() if k in SEGMENTS and k != "slack"}
    blame: dict[str, int] = {}
    for i in np.flatnonzero(missed):
        excess = {k: seg[k][i] - med[k] for k in med}
        finite = {k: v for k, v in excess.items() if np.isfinite(v)}
        who = max(finite, key=lambda seg: finite[seg]) if finite else "unanswered"
        if not np.isfinite(excess["to_controller"]):
            who = "controller never took the sample"
        elif not np.isfinite(excess["controller"]):
            who = "controller never answered"
        blame[who] = blame.get(who, 0) + 1
    gc_hit = {}
    for name, tr in (("simulator", sim), ("controller", ctl)):
        g = _spans(tr, "gc_start", "gc_end")
        hits = 0
        for i in np.flatnonzero(missed):
            lo, hi = a[i], a_next[i]
            if len(g) and np.any((g[:, 1] > lo) & (g[:, 0] < hi)):
                hits += 1
        gc_hit[name] = hits
    ends = comp[np.clip(idx, 0, None), 1]
    seg["sim_after_publish"] = (ends - pk) * 1e3
    late_cmd = ck >= a_next  # the command went out after the next step began: the sample side
    return {"steps": len(steps), "missed": int(missed.sum()),
            "missed_published_after_next_step": int((missed & late_cmd).sum()),
            "missed_published_in_time": int((missed & (ck < a_next)).sum()),
            "all": {k: stats(v) for k, v in seg.items()},
            "missed_steps": {k: stats(v[missed]) for k, v in seg.items()},
            "blame": blame, "missed_with_gc": gc_hit}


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


def slow_verdicts(cell: dict, rate_hz: float, seconds: float) -> dict:
    """The keys of the run at a slower control rate: its rate, samples, missed commands, RTF,
    p99 lateness and ``slow_ok`` (the run done without error, every sample of ``seconds`` made,
    no command missed, RTF 1.00 +/- 0.01)."""
    missed = int(cell["missed_commands"])
    whole = (bool(cell.get("done")) and cell.get("error") is None
             and int(cell["samples"]) == round(rate_hz * seconds))
    return {"cell_vs_floor_slow_rate_hz": rate_hz,
            "cell_vs_floor_slow_samples": int(cell["samples"]),
            "cell_vs_floor_slow_missed_commands": missed,
            "cell_vs_floor_slow_rtf": cell["real_time_factor"],
            "cell_vs_floor_slow_lateness_p99_ms": cell["lateness_p99_ms"],
            "cell_vs_floor_slow_ok": whole and missed == 0
            and abs(cell["real_time_factor"] - 1.0) <= RTF_TOL}


def main(argv=None) -> int:
    """Floor, then cell; print and merge the keys."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # the finally blocks kill children
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds of each, at 1 kHz")
    ap.add_argument("--mode", default="flrac_afc")
    ap.add_argument("--no-record", action="store_true", help="the cell without its recorder")
    ap.add_argument("--trace", type=Path, default=None,
                    help="directory: trace the cell's loops there and print the breakdown")
    ap.add_argument("--slow-rate", type=float, default=250.0,
                    help="then the cell with its recorder at this control rate [Hz]")
    ap.add_argument("--slow-seconds", type=float, default=30.0,
                    help="seconds of that run (0: none; not with --trace or --no-record)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    t0 = time.monotonic()
    floor = bench_round_trip.run_variant(a.seconds, fifo=True, listeners=1)
    print(f"bench_cell_vs_floor floor (fifo_listener): {json.dumps(floor)}", flush=True)
    if a.trace is not None:
        a.trace.mkdir(parents=True, exist_ok=True)
        cell = run_cell(a.seconds, a.mode, a.trace, not a.no_record, a.trace)
    else:
        with tempfile.TemporaryDirectory(prefix="rrr3_cell_vs_floor_") as tmp:
            cell = run_cell(a.seconds, a.mode, Path(tmp), not a.no_record)
    print(f"bench_cell_vs_floor cell: {json.dumps(cell)}", flush=True)
    if a.trace is not None and (a.trace / "simulator.npz").is_file() \
            and (a.trace / "controller.npz").is_file():
        breakdown = trace_breakdown(_load_trace(a.trace / "simulator.npz"),
                                    _load_trace(a.trace / "controller.npz"))
        print(f"bench_cell_vs_floor trace: {json.dumps(breakdown, indent=1)}", flush=True)
    keys = verdicts(cell, floor)
    if a.slow_seconds > 0 and a.trace is None and not a.no_record:
        try:
            with tempfile.TemporaryDirectory(prefix="rrr3_cell_slow_") as tmp:
                slow = run_cell(a.slow_seconds, a.mode, Path(tmp), True,
                                control_rate_hz=a.slow_rate)
        except RuntimeError as exc:  # the 1 kHz keys are kept; the slow run says why it failed
            print(f"bench_cell_vs_floor cell at {a.slow_rate:g} Hz failed: {exc}", flush=True)
            keys.update({"cell_vs_floor_slow_rate_hz": a.slow_rate,
                         "cell_vs_floor_slow_ok": False,
                         "cell_vs_floor_slow_error": str(exc)[-500:]})
        else:
            print(f"bench_cell_vs_floor cell at {a.slow_rate:g} Hz: {json.dumps(slow)}",
                  flush=True)
            keys.update(slow_verdicts(slow, a.slow_rate, a.slow_seconds))
    keys["cell_vs_floor_meta"] = {"seconds": a.seconds, "mode": a.mode,
                                  "slow_seconds": a.slow_seconds,
                                  "record": not a.no_record,
                                  "floor_variant": "fifo_listener",
                                  "realtime_priority": REALTIME_PRIORITY,
                                  "cell_scheduling": cell["scheduling"],
                                  "cell_exit_code": cell["exit_code"],
                                  "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                                  "wall_s": round(time.monotonic() - t0, 1),
                                  "cpus": os.cpu_count()}
    print(json.dumps(keys, indent=1))
    if not (a.no_write or a.no_record or a.trace is not None):  # bench.json: the target's run
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
