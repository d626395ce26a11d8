"""Runs side by side: one metrics table and overlay figures for any set of runs, ROS-free.

An input is one run, named by a string:

    BAG              a rosbag2 bag folder (a recorded run of the cell, read by the caller's
                     ``open_bag``: see below)
    SCENARIO         a packaged scenario name (``rrr3_study/config/scenarios``) or a scenario
                     YAML path, run here by the ROS-free closed loop (closed_loop.run_closed_loop)
    SCENARIO:MODE    that scenario with its controller mode replaced by MODE: any registered
                     mode, a built-in one or a plug-in law (rrr3_control.registry)

A string that names an existing path is that path (a ':' in it included); otherwise the text after
its last ':' is the mode. A bag takes no mode (it holds what the controller ran). An input's label
(its row in the table, its line in the figures) is the bag folder's name, or the scenario's name
(the file stem for a path) followed by ``:MODE`` when a mode is given; labels given by the caller
replace them; they must be distinct. Every input is checked (the scenario resolved, the bag read)
before the first run starts, so a bad one costs no run.

The table has one row per run: the metrics of rrr3_study.metrics (a scenario's from
``run_closed_loop``, a bag's from the caller's ``open_bag``: the report's metrics), the mode, the
engine that ran (``fast`` or ``reference`` for the ROS-free loop, ``graph`` for a bag: the ROS
graph ran it), and a verdict (``ok``, or what went wrong: diverged and why, plug-in law faults,
incomplete bag data). ``write_comparison`` writes it as ``comparison.md`` (format_metrics_table
with the extra columns), ``comparison.csv`` (one row per run, SI units, full precision) and
``comparison.json`` (label -> input, kind, mode, engine, verdict and every metric), and the overlay
figures ``<prefix>_{error,torques,path}.png`` (and ``<prefix>_disturbance.png`` when a run has a
disturbance or an AFC estimate) through plots.run_figures, the report's figure set.

This package reads no bag (it is ROS-free; the bag reader is rrr3_recording's): a caller that
compares bags passes ``open_bag(path) -> (RunData, metrics)``; ``ros2 run rrr3_bringup compare``
passes the report's. Without it a bag input is a CompareError.

    python -m rrr3_study.compare demo:rac demo:flrac_afc path/to/my.yaml -o out --duration 1.0
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rrr3_control.errors import ControlError
from rrr3_model.errors import ModelError
from rrr3_sim.errors import SimError

from . import plots
from .closed_loop import DEFAULT_ENGINE, ENGINES, Trace, run_closed_loop
from .errors import CompareError, StudyError
from .metrics import REASON_KEY, format_metrics_table
from .run_data import RunData
from .scenario import ResolvedScenario, resolve

__all__ = [
    "BAG",
    "SCENARIO",
    "GRAPH_ENGINE",
    "BagOpener",
    "CompareInput",
    "ComparedRun",
    "Comparison",
    "parse_input",
    "parse_inputs",
    "trace_run_data",
    "verdict",
    "compare",
    "write_comparison",
    "CSV_COLUMNS",
    "main",
]

#: The kinds of input.
BAG, SCENARIO = "bag", "scenario"
#: The engine column of a bag's row: the ROS graph ran it.
GRAPH_ENGINE = "graph"
#: What reads a bag for a comparison: path -> (RunData, its metrics).
BagOpener = Callable[[Path], tuple[RunData, dict[str, Any]]]
#: Columns of comparison.csv, in order (metrics in SI units; per-joint values as _1, _2, _3).
CSV_COLUMNS = (
    "label", "input", "kind", "mode", "engine", "steps", "t_end_s",
    "rms_pos_err_m", "max_pos_err_m", "rms_phi_err_rad",
    "peak_torque_nm_1", "peak_torque_nm_2", "peak_torque_nm_3",
    "rms_torque_nm_1", "rms_torque_nm_2", "rms_torque_nm_3",
    "saturated_steps", "dist_rms_nm", "dist_est_rms_err_nm", "diverged", "verdict",
)
_YAML = (".yaml", ".yml")


@dataclass(frozen=True)
class CompareInput:
    """One input, parsed: ``text`` as given, ``kind`` BAG or SCENARIO, ``source`` the bag folder
    or the scenario (name or YAML path), ``mode`` the mode override ('' none), ``label``."""

    text: str
    kind: str
    source: str
    mode: str = ""
    label: str = ""


def parse_input(text: str, label: str = "") -> CompareInput:
    """The CompareInput of one input string (module docstring); CompareError for an empty one, a
    mode given to a bag, or an empty mode. Whether a scenario exists is checked by ``compare``."""
    text = str(text)
    if not text.strip():
        raise CompareError("compare: an input is empty")
    source, mode = text, ""
    if not Path(text).exists() and ":" in text:
        source, _, mode = text.rpartition(":")
        if not source or not mode:
            raise CompareError(f"compare: input {text!r}: give SCENARIO:MODE, both non-empty")
    path = Path(source)
    if path.is_dir():
        if mode:
            raise CompareError(f"compare: input {text!r}: {source} is a bag; a bag takes no "
                               "mode (it holds what the controller ran)")
        return CompareInput(text, BAG, source, "", label or path.resolve().name)
    name = path.stem if path.suffix in _YAML else source
    return CompareInput(text, SCENARIO, source, mode, label or (f"{name}:{mode}" if mode else name))


def parse_inputs(texts: Sequence[str], labels: Sequence[str] | None = None) -> list[CompareInput]:
    """Every input parsed, with ``labels`` (one per input, or None: the defaults); CompareError
    when there is none, the labels do not match the inputs, or two labels are equal."""
    if not texts:
        raise CompareError("compare: give at least one input (a bag, a scenario or SCENARIO:MODE)")
    if labels and len(labels) != len(texts):
        raise CompareError(f"compare: {len(labels)} labels for {len(texts)} inputs; give one "
                           "label per input or none")
    given = list(labels) if labels else [""] * len(texts)
    inputs = [parse_input(t, lab) for t, lab in zip(texts, given, strict=True)]
    _check_labels(inputs)
    return inputs


def _check_labels(inputs: Sequence[CompareInput]) -> None:
    seen: dict[str, str] = {}
    for inp in inputs:
        if inp.label in seen:
            raise CompareError(f"compare: inputs {seen[inp.label]!r} and {inp.text!r} have the "
                               f"same label {inp.label!r}; give distinct labels (--label)")
        seen[inp.label] = inp.text


def trace_run_data(trace: Trace, rs: ResolvedScenario) -> RunData:
    """The RunData of a ROS-free run (the arrays the figures read): one mode segment, complete,
    the disturbance estimate only for a run whose law estimates it (AFC)."""
    n = int(trace.t.shape[0])
    return RunData(
        t=trace.t,
        desired_pose=trace.desired_pose,
        actual_pose=trace.actual_pose,
        torque=trace.torque,
        saturated=trace.saturated,
        disturbance=trace.disturbance,
        disturbance_estimate=trace.disturbance_estimate if rs.law.afc else None,
        inertia_estimate=trace.inertia_estimate,
        mode=rs.mode,
        disturbance_model=str(rs.disturbance.get("model", "")),
        source=f"closed loop ({trace.engine})",
        modes=[rs.mode],
        segments=[(rs.mode, 0, n)] if n else [],
        coverage={"complete": True},
    )


def verdict(metrics: Mapping[str, Any], complete: bool = True) -> str:
    """'ok', or what went wrong, '; '-joined: ``diverged (<reason>)``, ``<n> law faults
    (<first>)`` (a plug-in law that raised or gave no usable torque), ``incomplete data``."""
    parts = []
    if metrics.get("diverged"):
        parts.append(f"diverged ({metrics.get(REASON_KEY) or 'no reason given'})")
    faults = int(metrics.get("law_faults") or 0)
    if faults:
        parts.append(f"{faults} law faults ({metrics.get('law_fault', '')})")
    if not complete:
        parts.append("incomplete data")
    return "; ".join(parts) or "ok"


@dataclass
class ComparedRun:
    """One row: the input, the run's arrays, its metrics, the engine that ran it."""

    input: CompareInput
    run: RunData
    metrics: dict[str, Any]
    engine: str

    @property
    def label(self) -> str:
        return self.input.label

    @property
    def mode(self) -> str:
        """The mode(s) of the run ('rac -> flrac' for a bag that switched)."""
        return self.run.label

    @property
    def verdict(self) -> str:
        return verdict(self.metrics, self.run.complete)

    def row(self) -> dict[str, Any]:
        """The run's comparison.csv row (CSV_COLUMNS)."""
        m = self.metrics
        out: dict[str, Any] = {
            "label": self.label, "input": self.input.text, "kind": self.input.kind,
            "mode": self.mode, "engine": self.engine, "steps": int(self.run.t.shape[0]),
            "t_end_s": float(self.run.t[-1]) if self.run.t.shape[0] else 0.0,
        }
        for key in ("rms_pos_err_m", "max_pos_err_m", "rms_phi_err_rad"):
            out[key] = m[key]
        for key in ("peak_torque_nm", "rms_torque_nm"):
            for j in range(3):
                out[f"{key}_{j + 1}"] = m[key][j]
        for key in ("saturated_steps", "dist_rms_nm", "dist_est_rms_err_nm", "diverged"):
            out[key] = m[key]
        out["verdict"] = self.verdict
        return out


@dataclass
class Comparison:
    """The compared runs, in input order."""

    runs: list[ComparedRun] = field(default_factory=list)

    def table(self) -> dict[str, dict[str, Any]]:
        """label -> the run's metrics (format_metrics_table's input)."""
        return {r.label: r.metrics for r in self.runs}

    def run_data(self) -> dict[str, RunData]:
        """label -> RunData (the figures' input)."""
        return {r.label: r.run for r in self.runs}

    def markdown(self) -> str:
        """comparison.md: the metrics table with input, mode, engine and verdict columns, then
        a line per run that fell back to the reference engine or has incomplete data."""
        extra = {col: {r.label: str(get(r)) for r in self.runs} for col, get in (
            ("input", lambda r: f"`{r.input.text}`"), ("mode", lambda r: r.mode),
            ("engine", lambda r: r.engine), ("verdict", lambda r: r.verdict))}
        lines = ["# Comparison", "", format_metrics_table(self.table(), extra=extra), ""]
        for r in self.runs:
            if r.metrics.get("engine_fallback"):
                lines.append(f"- {r.label}: {r.metrics['engine_fallback']}; the reference ran")
            if r.metrics.get("data_note"):
                lines.append(f"- {r.label}: {r.metrics['data_note']}")
        return "\n".join(lines).rstrip() + "\n"

    def as_json(self) -> dict[str, dict[str, Any]]:
        """comparison.json: label -> input, kind, mode, engine, verdict and every metric."""
        return {r.label: {"input": r.input.text, "kind": r.input.kind, "mode": r.mode,
                          "engine": r.engine, "verdict": r.verdict, **r.metrics}
                for r in self.runs}


def _resolve_input(inp: CompareInput, duration: float | None) -> ResolvedScenario:
    changes: dict[str, Any] = {}
    if inp.mode:
        changes["mode"] = inp.mode
    if duration is not None:
        changes["duration"] = float(duration)
    path = Path(inp.source)
    if not path.exists() and (path.suffix in _YAML or len(path.parts) > 1):
        raise CompareError(f"compare: input {inp.text!r}: no such bag folder or scenario file "
                           f"{inp.source}")
    try:
        return resolve(inp.source, **changes)
    except (StudyError, ControlError, SimError, ModelError) as exc:
        raise CompareError(f"compare: input {inp.text!r}: {exc}") from exc


def compare(
    inputs: Sequence[CompareInput | str],
    open_bag: BagOpener | None = None,
    duration: float | None = None,
    engine: str = DEFAULT_ENGINE,
    log: Callable[[str], None] | None = None,
) -> Comparison:
    """The runs of ``inputs`` (CompareInput or input strings, module docstring) side by side.

    open_bag: reads a bag input (None: a bag input is a CompareError); duration [s]: every
    scenario's duration instead of its own (None: its own; bags are as recorded); engine: the
    ROS-free loop's (closed_loop.ENGINES; a run the fast engine does not cover, a plug-in law,
    runs on the reference and its row says so); log: progress lines. Every input is checked
    (scenario resolved, bag read) before the first run: a bad one raises CompareError (or the
    bag reader's error) and nothing runs.
    """
    if engine not in ENGINES:
        raise CompareError(f"compare: engine {engine!r} is not one of {ENGINES}")
    if duration is not None and not duration > 0:
        raise CompareError(f"compare: duration must be > 0 s, got {duration!r}")
    if not inputs:
        raise CompareError("compare: give at least one input (a bag, a scenario or SCENARIO:MODE)")
    parsed = [parse_input(i) if isinstance(i, str) else i for i in inputs]
    _check_labels(parsed)
    say = log or (lambda _msg: None)
    prepared: list[tuple[CompareInput, ResolvedScenario | tuple[RunData, dict[str, Any]]]] = []
    for inp in parsed:
        if inp.kind == BAG:
            if open_bag is None:
                raise CompareError(f"compare: input {inp.text!r} is a bag; reading bags needs "
                                   "the ROS side (ros2 run rrr3_bringup compare)")
            prepared.append((inp, open_bag(Path(inp.source))))
        else:
            prepared.append((inp, _resolve_input(inp, duration)))
    out = Comparison()
    for inp, item in prepared:
        if isinstance(item, ResolvedScenario):
            say(f"{inp.label}: scenario {item.name}, mode {item.mode}, {item.duration:g} s")
            trace, metrics = run_closed_loop(item, engine=engine)
            out.runs.append(ComparedRun(inp, trace_run_data(trace, item), metrics,
                                        str(metrics["engine"])))
        else:
            run, metrics = item
            say(f"{inp.label}: bag {inp.source}, {run.t.shape[0]} samples")
            out.runs.append(ComparedRun(inp, run, dict(metrics), GRAPH_ENGINE))
    return out


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_comparison(comparison: Comparison, out_dir: str | Path, prefix: str = "compare",
                     figures: bool = True) -> list[Path]:
    """comparison.md, comparison.csv, comparison.json and (figures) the overlay figures
    ``<prefix>_*.png`` into ``out_dir`` (module docstring); returns the paths written."""
    if not comparison.runs:
        raise CompareError("compare: no runs to write")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md, table_csv, js = out / "comparison.md", out / "comparison.csv", out / "comparison.json"
    md.write_text(comparison.markdown())
    with table_csv.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(CSV_COLUMNS)
        for r in comparison.runs:
            row = r.row()
            writer.writerow([_csv_cell(row[c]) for c in CSV_COLUMNS])
    js.write_text(json.dumps(comparison.as_json(), indent=2) + "\n")
    files = [md, table_csv, js]
    if figures:
        what = ", ".join(r.label + ("" if r.run.complete else " (INCOMPLETE DATA)")
                         for r in comparison.runs)
        files += plots.run_figures(comparison.run_data(), out, f"{prefix}_", what)
    return files


def main(argv: Sequence[str] | None = None) -> int:
    """ROS-free comparison of scenarios (bags: ``ros2 run rrr3_bringup compare``); exit 0, or 2
    for a bad input (the message on stderr)."""
    parser = argparse.ArgumentParser(prog="python -m rrr3_study.compare",
                                     description="ROS-free runs side by side: one table, overlay "
                                                 "figures")
    parser.add_argument("inputs", nargs="+", help="SCENARIO or SCENARIO:MODE (name or YAML path)")
    parser.add_argument("-o", "--output", type=Path, default=Path("results/compare"))
    parser.add_argument("--label", action="append", default=None, help="label per input (repeat)")
    parser.add_argument("--duration", type=float, default=None, help="[s] every scenario's")
    parser.add_argument("--engine", choices=ENGINES, default=DEFAULT_ENGINE)
    parser.add_argument("--no-figures", action="store_true")
    args = parser.parse_args(argv)
    try:
        comparison = compare(parse_inputs(args.inputs, args.label), duration=args.duration,
                             engine=args.engine, log=lambda m: print(m, file=sys.stderr))
        write_comparison(comparison, args.output, figures=not args.no_figures)
    except CompareError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(comparison.markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
