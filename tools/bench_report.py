#!/usr/bin/env python3
"""The benchmark record: docs/benchmarks.json (one ``make bench`` run) and the page written from it,
docs/benchmarks.md.

    python tools/bench_report.py              # results/bench/bench.json -> record and page
    python tools/bench_report.py BENCH_JSON   # another bench.json
    python tools/bench_report.py --page-only  # the page again from the record as it is
    python tools/bench_report.py --check      # exit 1 when the page is not the record's

The record is the run's bench.json with one key added, ``bench_run``: when the run was (the
earliest and the latest ``time`` the benches wrote, and the file's modification time; the benches
write local time, converted here to UTC), the CPU count, the Python version and the range of the
1-minute load averages the benches recorded; and, when the run measured the floor
(bench_round_trip's plain variant) and the nodes' per-step work, ``cpu_per_step_vs_floor``
(``floor_ratios``): the controller's update (its costliest mode, bench_controller) and the
simulator's step with sensors (bench_plant) in CPU per step, each divided by the floor's CPU per
step (the smaller of its two sides). A record may carry ``bench_run.note`` (where its
numbers came from); the page prints it. The page shows the keys of ``ROWS`` that the record has,
each with its target where the project set one, and lists the other keys by name.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import sys
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parents[1]
BENCH_JSON = ROOT / "results" / "bench" / "bench.json"
RECORD = ROOT / "docs" / "benchmarks.json"
PAGE = ROOT / "docs" / "benchmarks.md"
RUN_KEY = "bench_run"
#: the record's key of the nodes' per-step work against the floor (``floor_ratios``)
FLOOR_RATIO_KEY = "cpu_per_step_vs_floor"
#: the floor's CPU per step, one key per side (bench_round_trip, plain variant)
FLOOR_KEYS = ("round_trip_plain_cpu_us_per_step_ping", "round_trip_plain_cpu_us_per_step_echo")
#: the nodes' per-step work in CPU per step: the controller's update (a mapping per mode: its
#: largest value) and the simulator's step with sensors
NODE_WORK_KEYS = (("controller_update_cpu_us", "controller_update"),
                  ("plant_step_sensors_cpu_us", "simulator_step_sensors"),
                  ("plant_step_sensors_cpu_us_harmonic", "simulator_step_sensors_harmonic"))
#: the target of each ratio: at most a quarter of the floor's CPU per step
FLOOR_RATIO_MAX = 0.25
#: the format the benches write their ``time`` fields in (time.strftime, local time)
BENCH_TIME_FORMAT = "%Y-%m-%dT%H:%M:%S"

__all__ = ["BenchReportError", "ROWS", "make_record", "floor_ratios", "main", "render_page"]

Record = Mapping[str, Any]


class BenchReportError(ValueError):
    """A bench.json or record this tool cannot use (missing, not a JSON object)."""


def _num(v: float) -> str:
    """A measured number for the page: 3 significant digits, at least one decimal below 1000."""
    a = abs(v)
    if isinstance(v, int) and a < 1e6:
        return str(v)
    if a >= 1e6:
        return f"{v / 1e6:.3g} M"
    if a >= 1000:
        return f"{v:.0f}"
    if a >= 100:
        return f"{v:.1f}"
    if a >= 1 or a == 0:
        return f"{v:.3g}" if a < 10 else f"{v:.1f}"
    return f"{v:.2g}"


def _pct(fraction: float) -> str:
    return f"{100 * fraction:.3g} %"


def _span(by_mode: Mapping[str, float], unit: str = "") -> str:
    """'low (mode) - high (mode)' of a {mode: value} mapping (one value: that value)."""
    items = sorted(((v, k) for k, v in by_mode.items() if isinstance(v, (int, float))))
    if not items:
        return "-"
    (lo, klo), (hi, khi) = items[0], items[-1]
    if len(items) == 1:
        return f"{_num(lo)}{unit} ({klo})"
    return f"{_num(lo)}{unit} ({klo}) - {_num(hi)}{unit} ({khi})"


def _get(rec: Record, *path: str) -> Any:
    cur: Any = rec
    for p in path:
        if not isinstance(cur, Mapping) or p not in cur:
            return None
        cur = cur[p]
    return cur


class Target(NamedTuple):
    """A target: its wording and whether a record meets it (None: the record cannot tell)."""

    text: str
    met: Callable[[Record], bool | None]


class Row(NamedTuple):
    """One row of the page: the keys it shows (the first decides whether it is shown), what it
    measures, the measured text from the record, and the targets."""

    keys: tuple[str, ...]
    what: str
    measured: Callable[[Record], str]
    targets: tuple[Target, ...] = ()


def _at_least(key: str, bound: float) -> Target:
    def met(rec: Record) -> bool | None:
        v = rec.get(key)
        if isinstance(v, Mapping):
            vals = [x for x in v.values() if isinstance(x, (int, float))]
            return min(vals) >= bound if vals else None
        return None if v is None else v >= bound
    return Target(f">= {_num(bound)}", met)


def _plant(rec: Record) -> str:
    parts = [f"{_num(rec['plant_rtf'])}"]
    if rec.get("us_per_step") is not None:
        parts[0] += f" ({_num(rec['us_per_step'])} us/step)"
    for key, label in (("plant_rtf_pure_python", "pure Python"),
                       ("plant_rtf_with_sensors", "with `sensors()` every step"),
                       ("plant_rtf_with_sensors_harmonic", "with the harmonic disturbance too")):
        if rec.get(key) is not None:
            parts.append(f"{_num(rec[key])} {label}")
    return "; ".join(parts)


def _closed_loop(rec: Record) -> str:
    out = _span(rec["closed_loop_rtf_by_mode"])
    ref = rec.get("closed_loop_rtf_by_mode_reference")
    if isinstance(ref, Mapping) and ref:
        out += f"; the reference engine {_span(ref)}"
    diff = rec.get("closed_loop_fast_vs_reference_max_torque_diff_nm")
    if isinstance(diff, Mapping) and diff:
        out += f"; largest torque difference fast vs reference {max(diff.values()):.3g} N m"
    return out


def _sweep(rec: Record) -> str:
    out = _num(rec["sweep_sim_s_per_wall_s"])
    wall = _get(rec, "sweep_bench_meta", "fast", "wall_s")
    runs = _get(rec, "sweep_bench_meta", "runs")
    if wall is not None:
        out += f" ({runs} runs in {wall:.3g} s)" if runs else f" ({wall:.3g} s)"
    if rec.get("sweep_sim_s_per_wall_s_large") is not None:
        large = f"{_num(rec['sweep_sim_s_per_wall_s_large'])}"
        lwall, lruns = _get(rec, "sweep_bench_meta", "large", "wall_s"), _get(
            rec, "sweep_bench_meta", "large", "runs")
        if lwall is not None:
            large += f" ({lruns} runs in {lwall:.3g} s)" if lruns else f" ({lwall:.3g} s)"
        out += f"; a long sweep after it (`_large`) {large}"
    return out


def _graph(rec: Record) -> str:
    out = _num(rec["graph_rtf"])
    step, ros = rec.get("graph_step_us"), rec.get("ros_roundtrip_us_per_step")
    if step is not None:
        out += f" ({_num(step)} us/step" + (f", {_num(ros)} us of it ROS" if ros is not None
                                          else "") + ")"
    return out


def _recorder(rec: Record) -> str:
    parts = [f"{_num(rec['recorder_write_us_per_msg'])} us per message"]
    e2e = rec.get("recorder_1khz")
    if isinstance(e2e, Mapping) and e2e.get("messages_sent") is not None:
        s = f"{e2e.get('messages_recorded')} of {e2e['messages_sent']} messages at 1 kHz"
        if e2e.get("steps_missing") is not None:
            s += f", {e2e['steps_missing']} steps missing"
        if e2e.get("recorder_cpu_fraction") is not None:
            s += f", {100 * e2e['recorder_cpu_fraction']:.0f} % of a core"
        parts.append(s)
    return "; ".join(parts)


def _recorder_keeps_up(rec: Record) -> bool | None:
    missing = _get(rec, "recorder_1khz", "steps_missing")
    return None if missing is None else missing == 0


ROUND_TRIP_VARIANTS = (("plain", "plain"), ("fifo", "FIFO 40"),
                       ("fifo_listener", "FIFO + listener"))


def _round_trip(rec: Record) -> str:
    parts = []
    for name, label in ROUND_TRIP_VARIANTS:
        p = f"round_trip_{name}_"
        if rec.get(p + "missed_fraction") is None:
            continue
        s = f"{label}: missed {_pct(rec[p + 'missed_fraction'])}"
        if rec.get(p + "rtt_p50_ms") is not None:
            s += f", round trip p50 {rec[p + 'rtt_p50_ms']:.2f} ms"
        if rec.get(p + "rtt_p99_ms") is not None:
            s += f", p99 {rec[p + 'rtt_p99_ms']:.2f} ms"
        parts.append(s)
    if rec.get("round_trip_no_subscriber_publish_us") is not None:
        alone = rec["round_trip_no_subscriber_publish_us"]
        parts.append(f"a publish with no reader {_num(alone)} us")
    return "; ".join(parts)


def _sustained(rec: Record) -> str:
    """The highest control rate the cell and the floor held, and each rate's missed fractions."""
    def hz(v: Any) -> str:
        return "none of the rates" if v is None else f"{float(v):g} Hz"
    runs = rec.get("sustained_rate_runs") or {}
    rows = [f"{rate} Hz: cell {_pct(r['cell']['missed_fraction'])}"
            + ("" if r["cell"].get("exit_code") == 0 else " (stopped)")
            + f", floor {_pct(r['floor']['missed_fraction'])}"
            for rate, r in runs.items() if "cell" in r and "floor" in r]
    return (f"cell {hz(rec.get('max_sustained_rate_hz'))}, floor "
            f"{hz(rec.get('max_sustained_rate_floor_hz'))}" + (f" ({'; '.join(rows)})"
                                                               if rows else ""))


def _vs_floor(rec: Record) -> str:
    r = rec[FLOOR_RATIO_KEY]
    parts = [f"floor {_num(r['floor_cpu_us_per_step'])} us of CPU per step"]
    for _, name in NODE_WORK_KEYS:
        if r.get(f"{name}_ratio") is not None:
            label = name.replace("_", " ")
            parts.append(f"{label} {_num(r[name + '_us'])} us = {r[name + '_ratio']:.2f} x floor")
    return "; ".join(parts)


def _within_floor_share(rec: Record) -> bool | None:
    r = rec.get(FLOOR_RATIO_KEY)
    if not isinstance(r, Mapping):
        return None
    ratios = [r.get(f"{name}_ratio") for _, name in NODE_WORK_KEYS[:2]]
    numbers = [float(v) for v in ratios if isinstance(v, (int, float))]
    if len(numbers) != len(ratios):
        return None
    return all(v <= FLOOR_RATIO_MAX for v in numbers)


def _realtime(prefix: str, seconds: tuple[str, str]) -> Callable[[Record], str]:
    def text(rec: Record) -> str:
        parts = [f"missed {_pct(rec[prefix + 'missed_fraction'])}"]
        run_s = _get(rec, *seconds)
        if run_s is not None:
            parts[0] = f"{_num(run_s)} s: " + parts[0]
        if rec.get(prefix + "rtf") is not None:
            parts.append(f"RTF {rec[prefix + 'rtf']:.3f}")
        p50, p99 = rec.get(prefix + "lateness_p50_ms"), rec.get(prefix + "lateness_p99_ms")
        if p50 is not None and p99 is not None:
            parts.append(f"lateness p50 {p50:.3g} / p99 {p99:.3g} ms")
        if rec.get(prefix + "watchdog_trips") is not None:
            parts.append(f"{rec[prefix + 'watchdog_trips']} watchdog trips")
        return ", ".join(parts)
    return text


def _cell_vs_floor(rec: Record) -> str:
    """The real-time cell with its recorder against the floor measured beside it, and the run
    at the slower control rate."""
    c = "cell_vs_floor_"
    text = (f"{_num(_get(rec, c + 'meta', 'seconds') or 0)} s at 1 kHz: cell missed "
            f"{_pct(rec[c + 'cell_missed_fraction'])} (bound {_pct(rec[c + 'missed_bound'])}), "
            f"floor {_pct(rec[c + 'floor_missed_fraction'])}; p99 lateness "
            f"{rec[c + 'cell_lateness_p99_ms']:.3g} ms (bound {rec[c + 'p99_bound_ms']:.3g}); "
            f"RTF {rec[c + 'cell_rtf']:.3f}")
    if rec.get(c + "slow_error"):
        text += f"; {_num(rec[c + 'slow_rate_hz'])} Hz: failed ({rec[c + 'slow_error']})"
    elif rec.get(c + "slow_missed_commands") is not None:
        text += (f"; {_num(rec[c + 'slow_rate_hz'])} Hz for "
                 f"{_num(_get(rec, c + 'meta', 'slow_seconds') or 0)} s: "
                 f"{rec[c + 'slow_missed_commands']} of {rec[c + 'slow_samples']} commands "
                 "missed")
    if rec.get(c + "machine_limit"):
        text += f"; {rec[c + 'machine_limit']}"
    return text


def _flag(key: str) -> Callable[[Record], bool | None]:
    return lambda rec: None if rec.get(key) is None else bool(rec[key])


#: The page's rows, in order; a row is shown when the record has its first key.
ROWS: tuple[Row, ...] = (
    Row(("plant_rtf", "us_per_step", "plant_rtf_pure_python", "plant_rtf_with_sensors",
         "plant_rtf_with_sensors_harmonic"),
        "the plant alone: simulated s per wall s, RK4 at 1 kHz, compiled kernels "
        "(`bench/bench_plant.py`)", _plant, (_at_least("plant_rtf", 100),)),
    Row(("dynamics_evals_per_s",), "dynamics evaluations per second inside the RK4 kernel",
        lambda r: _num(r["dynamics_evals_per_s"])),
    Row(("controller_update_us",), "one `Controller.update` per mode [us] "
        "(`bench/bench_controller.py`)", lambda r: _span(r["controller_update_us"], " us")),
    Row(("closed_loop_rtf_by_mode", "closed_loop_rtf_by_mode_reference",
         "closed_loop_fast_vs_reference_max_torque_diff_nm"),
        "the ROS-free closed loop per mode, 1 kHz, harmonic disturbance, compiled engine: "
        "simulated s per wall s", _closed_loop, (_at_least("closed_loop_rtf_by_mode", 100),)),
    Row(("sweep_sim_s_per_wall_s", "sweep_sim_s_per_wall_s_large", "sweep_bench_meta"),
        "a sweep of 5 s runs on 2 local workers, compiled engine, everything included: "
        "simulated s per wall s (`bench/bench_sweep.py`)", _sweep,
        (_at_least("sweep_sim_s_per_wall_s", 150),)),
    Row(("graph_rtf", "graph_step_us", "ros_roundtrip_us_per_step"),
        "the whole graph in one process, lockstep, 1 kHz, EventsExecutor, statuses every 10th "
        "step (`bench/bench_graph.py`)", _graph, (_at_least("graph_rtf", 1.5),)),
    Row(("viewer_outputs_us_per_step",), "what the viewer outputs (markers, poses, joint states, "
        "diagnostics) cost a step", lambda r: f"{_num(r['viewer_outputs_us_per_step'])} us"),
    Row(("recorder_write_us_per_msg", "recorder_1khz"),
        "the recorder: receive-to-disk per message, and as its own process at 1 kHz x 7 topics "
        "(`bench/bench_recorder.py`)", _recorder,
        (Target("0 steps missing", _recorder_keeps_up),)),
    Row(tuple(f"round_trip_{n}_{k}" for n, _ in ROUND_TRIP_VARIANTS
              for k in ("missed_fraction", "rtt_p50_ms", "rtt_p99_ms"))
        + ("round_trip_no_subscriber_publish_us",),
        "the floor: two bare rclpy processes answering each other at 1 kHz "
        "(`bench/bench_round_trip.py`)", _round_trip),
    Row((FLOOR_RATIO_KEY, "controller_update_cpu_us", "plant_step_sensors_cpu_us",
         "plant_step_sensors_cpu_us_harmonic"),
        "the nodes' per-step work against the floor, CPU per step: the controller's update "
        "(costliest mode) and the simulator's step with sensors, each over the floor's CPU per "
        "step (the smaller side of its plain variant), same run", _vs_floor,
        (Target(f"each <= {FLOOR_RATIO_MAX} x floor (no disturbance)", _within_floor_share),)),
    Row(tuple(f"realtime_processes_{k}" for k in ("missed_fraction", "rtf", "lateness_p50_ms",
                                                  "lateness_p99_ms", "watchdog_trips", "meta")),
        "simulator, trajectory and controller as 3 processes, realtime, 1 kHz, flrac_afc, no "
        "recorder, normal scheduling (`bench/bench_realtime_processes.py`)",
        _realtime("realtime_processes_", ("realtime_processes_meta", "seconds"))),
    Row(("cell_vs_floor_cell_missed_fraction", "cell_vs_floor_missed_bound",
         "cell_vs_floor_floor_missed_fraction", "cell_vs_floor_cell_rtf",
         "cell_vs_floor_cell_lateness_p99_ms", "cell_vs_floor_p99_bound_ms",
         "cell_vs_floor_slow_missed_commands", "cell_vs_floor_meta"),
        "`cell_processes` realtime with the recorder, SCHED_FIFO 40, against the floor measured "
        "beside it (bench_round_trip's FIFO + listener), then at 250 Hz "
        "(`bench/bench_cell_vs_floor.py`)", _cell_vs_floor,
        (Target("missed <= 2 x floor + 0.2 pp", _flag("cell_vs_floor_missed_ok")),
         Target("RTF 1.00 +/- 0.01", _flag("cell_vs_floor_rtf_ok")),
         Target("p99 <= floor p99 + 0.2 ms", _flag("cell_vs_floor_p99_ok")),
         Target("250 Hz: none missed", _flag("cell_vs_floor_slow_ok")))),
    Row(("max_sustained_rate_hz", "max_sustained_rate_floor_hz", "sustained_rate_runs",
         "sustained_rate_meta"),
        "the highest control rate (1000, 500, 250, 200, 100 Hz) the realtime cell holds with "
        "< 0.1 % missed (`cell_processes`, no recorder, FIFO 40), beside the floor's at the same "
        "rates (`bench/bench_sustained_rate.py`)", _sustained),
    Row(tuple(f"processes_realtime_{k}" for k in ("missed_fraction", "rtf", "lateness_p50_ms",
                                                  "lateness_p99_ms", "watchdog_trips", "info")),
        "`cell_processes` realtime, 1 kHz, with the recorder, normal scheduling "
        "(`bench/bench_processes.py`)",
        _realtime("processes_realtime_", ("processes_realtime_info", "duration_s"))),
)


def _walk(obj: Any) -> Iterator[tuple[str, Any]]:
    """(key, value) of every mapping entry at any depth of ``obj``."""
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            yield str(k), v
            yield from _walk(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _walk(v)


def _loads(key: str, v: Any) -> list[float]:
    """The 1-minute load averages a bench recorded under ``key``."""
    if key == "load_avg_1min" and isinstance(v, (int, float)):
        return [float(v)]
    if key == "loadavg_1min_start_end" and isinstance(v, list):
        return [float(x) for x in v if isinstance(x, (int, float))]
    if key in ("loadavg_before", "loadavg_after") and isinstance(v, list) and v:
        return [float(v[0])]
    return []


def _utc(t: dt.datetime) -> str:
    return t.astimezone(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def floor_ratios(bench: Mapping[str, Any]) -> dict[str, Any] | None:
    """``cpu_per_step_vs_floor`` of a bench.json: the floor's CPU per step [us] (the smaller of
    FLOOR_KEYS), and for each NODE_WORK_KEYS entry present its CPU per step [us] and its ratio
    to the floor (``<name>_us``, ``<name>_ratio``); None when the floor or every entry is
    missing."""
    sides = [float(v) for v in (bench.get(k) for k in FLOOR_KEYS)
             if isinstance(v, (int, float)) and v > 0]
    if len(sides) != len(FLOOR_KEYS):
        return None
    floor = min(sides)
    out: dict[str, Any] = {"floor_cpu_us_per_step": round(floor, 2),
                           "ratio_max": FLOOR_RATIO_MAX}
    for key, name in NODE_WORK_KEYS:
        v = bench.get(key)
        if isinstance(v, Mapping):
            vals = [x for x in v.values() if isinstance(x, (int, float))]
            v = max(vals) if vals else None
        if isinstance(v, (int, float)):
            out[f"{name}_us"] = float(v)
            out[f"{name}_ratio"] = round(float(v) / floor, 4)
    return out if len(out) > 2 else None


def make_record(bench: Mapping[str, Any], mtime: float | None = None) -> dict[str, Any]:
    """The record of one run: ``bench`` (a bench.json object) with ``bench_run`` made from the
    times, CPU counts, Python versions and load averages its benches wrote (``mtime``: the
    file's modification time, the end of the run when it is later than every ``time``)."""
    times, cpus, pythons, loads = [], set(), set(), []
    for key, v in _walk({k: v for k, v in bench.items() if k != RUN_KEY}):
        if key == "time" and isinstance(v, str):
            with contextlib.suppress(ValueError):
                times.append(dt.datetime.strptime(v, BENCH_TIME_FORMAT).astimezone())
        elif key == "cpus" and isinstance(v, int):
            cpus.add(v)
        elif key == "python" and isinstance(v, str):
            pythons.add(v)
        else:
            loads.extend(_loads(key, v))
    if mtime is not None:
        times.append(dt.datetime.fromtimestamp(mtime).astimezone())
    run: dict[str, Any] = {}
    if times:
        run["start_utc"], run["end_utc"] = _utc(min(times)), _utc(max(times))
    if cpus:
        run["cpus"] = sorted(cpus)
    if pythons:
        run["python"] = sorted(pythons)
    if loads:
        run["load_avg_1min"] = [min(loads), max(loads)]
    record = {RUN_KEY: run, **{k: v for k, v in bench.items() if k != RUN_KEY}}
    ratios = floor_ratios(bench)
    if ratios is not None:
        record[FLOOR_RATIO_KEY] = ratios
    return record


def _when(run: Mapping[str, Any]) -> str:
    start, end = run.get("start_utc"), run.get("end_utc")
    if not start:
        return "not recorded"
    s = dt.datetime.strptime(start, "%Y-%m-%dT%H:%M:%SZ")
    e = dt.datetime.strptime(end or start, "%Y-%m-%dT%H:%M:%SZ")
    tail = e.strftime("%H:%M:%S") if e.date() == s.date() else e.strftime("%Y-%m-%d %H:%M:%S")
    return f"{s.strftime('%Y-%m-%d %H:%M:%S')} - {tail} UTC"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _target_text(rec: Record, targets: tuple[Target, ...]) -> str:
    out = []
    for t in targets:
        met = t.met(rec)
        out.append(f"{t.text}: " + {True: "met", False: "not met", None: "not measured"}[met])
    return "; ".join(out)


INTRO = """\
`make bench` runs every `bench/*.py`, each in a DDS domain of its own, into
`results/bench/bench.json`; `python tools/bench_report.py` then keeps that run as
`docs/benchmarks.json` and writes this page from it (`--check` tells whether the page is the
record's). What each key measures, and how, is in the docstring of the bench that writes it."""

READING = """\
## Reading these numbers

The machine is shared and its speed varies between runs, and within one, by tens of percent:
compare absolute values only within one run. To compare two trees, `tools/bench_compare.py`
runs the bench scripts of the working tree and of a git revision alternately in one run
(`bench/bench_controller.py --baseline REV` does the same for the controller and the closed
loop). Speed is measured here, never asserted by a test."""


def render_page(rec: Record) -> str:
    """docs/benchmarks.md for the record ``rec``."""
    run = rec.get(RUN_KEY) or {}
    lines = ["# Benchmarks", "",
             "<!-- written by tools/bench_report.py from docs/benchmarks.json: edit the tool, "
             "not this page -->", "", INTRO, "", "## The run", "",
             f"- when: {_when(run)}"]
    machine = []
    if run.get("cpus"):
        machine.append(f"{', '.join(str(c) for c in run['cpus'])} CPUs")
    if run.get("python"):
        machine.append(f"Python {', '.join(run['python'])}")
    if run.get("load_avg_1min"):
        lo, hi = run["load_avg_1min"]
        machine.append(f"1-minute load average {lo:.2g}-{hi:.2g}" if lo != hi
                       else f"1-minute load average {lo:.2g}")
    if machine:
        lines.append(f"- machine: {', '.join(machine)}")
    if run.get("note"):
        lines.append(f"- source: {run['note']}")
    lines += ["", "## Results", "", "| key | measures | measured | target |", "|---|---|---|---|"]
    shown = {RUN_KEY}
    for row in ROWS:
        if rec.get(row.keys[0]) is None:
            continue
        shown.update(row.keys)
        key = f"`{row.keys[0]}`" if len(row.keys) == 1 else f"`{row.keys[0]}` ..."
        lines.append(f"| {key} | {_cell(row.what)} | {_cell(row.measured(rec))} | "
                     f"{_cell(_target_text(rec, row.targets))} |")
    others = sorted(k for k in rec if k not in shown)
    lines += ["", READING, ""]
    if others:
        lines += ["## Other keys of the record", "",
                  ", ".join(f"`{k}`" for k in others), ""]
    return "\n".join(lines)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise BenchReportError(f"{path}: no such file (make bench writes "
                               f"{BENCH_JSON.relative_to(ROOT)})") from None
    except json.JSONDecodeError as exc:
        raise BenchReportError(f"{path}: not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise BenchReportError(f"{path}: not a JSON object")
    return data


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring); 0, or 1 with a message on stderr."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bench_json", nargs="?", type=Path, default=BENCH_JSON)
    ap.add_argument("--record", type=Path, default=RECORD)
    ap.add_argument("--page", type=Path, default=PAGE)
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--page-only", action="store_true", help="write the page from the record")
    mode.add_argument("--check", action="store_true", help="exit 1 when the page is not the "
                      "record's")
    args = ap.parse_args(argv)
    try:
        if args.check or args.page_only:
            record = _read_json(args.record)
        else:
            record = make_record(_read_json(args.bench_json), args.bench_json.stat().st_mtime)
            args.record.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
        page = render_page(record)
    except BenchReportError as exc:
        print(f"bench_report: {exc}", file=sys.stderr)
        return 1
    if args.check:
        current = args.page.read_text() if args.page.exists() else ""
        if current != page:
            print(f"bench_report: {args.page} is not the page of {args.record}: run "
                  "python tools/bench_report.py --page-only", file=sys.stderr)
            return 1
        return 0
    args.page.write_text(page)
    print(f"bench_report: wrote {args.page}" + ("" if args.page_only else f" and {args.record}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
