"""Sweeps: ROS-free closed-loop runs over scenario keys, one Parquet row each.

A spec (YAML, ``load_sweep_spec``) names

    name         label of the sweep (default: the file's stem)
    base         scenario keys common to every run (rrr3_study.scenario.make_scenario)
    grid         {key: [values]}: the Cartesian product of the lists, in the order given; a
                 ``zip`` entry {key: [values], key2: [values]} varies its keys together (one axis)
    monte_carlo  {runs: N, seed: S, keys: {key: {uniform: [lo, hi]} | {normal: [mean, std]} |
                 {choice: [values]}}}: N seeded draws (numpy default_rng(S)), drawn up front
    figures      [{kind: heatmap, x, y, value} | {kind: curve, x, value, by}] (sweep_plots)

A key is a scenario key (``mode``, ``duration``...) or a dotted path into one of its mappings
(``controller_overrides.afc_inertia``, ``plant_robot_overrides.payload_mass``,
``disturbance.omega``, ``sensor_overrides.accelerometer_noise_density``; a plug-in law's own
parameter: ``controller_overrides.<mode>.<name>``, rrr3_control.registry); grid and Monte Carlo may
be combined (every grid point times every draw). Every run's scenario is built and validated before
the first run starts. A run is identified by ``run_id``, a hash of its scenario keys, so a sweep
written to the same folder again skips the rows already there (resumable).

Rows: run_index, run_id, one column per swept key (lists as JSON text), the metrics
(rrr3_study.metrics; per-joint lists as ``<name>_1..3``), diverged, diverged_reason (a plant that
stops at a singularity is diverged too, with the plant's message), steps, law_faults (a plug-in
law's faults, closed_loop; None for a built-in mode), engine (the closed loop's engine that ran the
row), wall_s. Execution: a
local process pool (``workers``, default the CPU count) or a Dask cluster (``scheduler``, the
address of a dask.distributed scheduler); both run ``run_sweep_row``, so their rows are equal but
for wall_s.

    ros2 run rrr3_bringup sweep <spec.yaml> [-o <folder>] [--ros-args -p scheduler:=<address>]
    python -m rrr3_study.sweep <spec.yaml> [-o <folder>] [--scheduler <address>] [--workers N]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import copy
import hashlib
import itertools
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rrr3_control.errors import ControlError
from rrr3_model.errors import ModelError
from rrr3_model.yaml_files import read_yaml
from rrr3_sim.errors import PlantStateError, SimError

from .closed_loop import run_closed_loop
from .errors import MetricsError, ScenarioError, SweepError
from .fast_loop import ENGINES
from .metrics import METRIC_KEYS, REASON_KEY
from .scenario import MAPPING_KEYS, resolve

__all__ = [
    "SweepError",
    "SweepSpec",
    "load_sweep_spec",
    "sweeps_dir",
    "list_sweeps",
    "sweep_runs",
    "run_sweep_row",
    "run_sweep",
    "read_sweep",
]

#: File of the combined rows inside a sweep's folder; per-chunk files go to PARTS_DIR.
ROWS_FILE = "sweep.parquet"
PARTS_DIR = "parts"
#: Scenario keys a swept key may name the inside of ("<key>.<inner>").
_SCENARIO_MAPPINGS = ("disturbance",) + MAPPING_KEYS
_SPEC_KEYS = ("name", "base", "grid", "monte_carlo", "figures")
#: What resolving a run's scenario raises on a bad key or override (scenario.resolve).
_SCENARIO_ERRORS = (ScenarioError, ControlError, SimError, MetricsError, ModelError)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec (module docstring): name, base (scenario keys), grid, monte_carlo, figures."""

    name: str
    base: Mapping[str, Any]
    grid: Mapping[str, Any] = field(default_factory=dict)
    monte_carlo: Mapping[str, Any] | None = None
    figures: Sequence[Mapping[str, Any]] = ()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str = "") -> SweepSpec:
        if not isinstance(data, Mapping):
            raise SweepError(f"sweep spec: expected a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_SPEC_KEYS))
        if unknown:
            raise SweepError(f"sweep spec: unknown key(s) {unknown}; known: {list(_SPEC_KEYS)}")
        spec = cls(
            name=str(data.get("name") or name),
            base=dict(data.get("base") or {}),
            grid=dict(data.get("grid") or {}),
            monte_carlo=data.get("monte_carlo"),
            figures=list(data.get("figures") or []),
        )
        if not spec.grid and not spec.monte_carlo:
            raise SweepError(f"sweep {spec.name!r}: needs a grid or a monte_carlo section")
        return spec


def sweeps_dir() -> Path:
    """The packaged sweep specs (config/sweeps)."""
    return Path(str(resources.files("rrr3_study").joinpath("config", "sweeps")))


def list_sweeps() -> list[str]:
    """Names of the packaged sweep specs (sorted)."""
    return sorted(p.stem for p in sweeps_dir().glob("*.yaml"))


def load_sweep_spec(name_or_path: str | Path) -> SweepSpec:
    """A SweepSpec from a YAML file, or a packaged spec by name."""
    p = Path(name_or_path)
    if not p.is_file():
        p = sweeps_dir() / f"{name_or_path}.yaml"
    if not p.is_file():
        raise SweepError(
            f"no sweep spec {str(name_or_path)!r}: not a file and not one of the packaged "
            f"{list_sweeps()} ({sweeps_dir()})"
        )
    try:
        data = read_yaml(p)
    except (OSError, yaml.YAMLError) as exc:
        raise SweepError(f"sweep spec {p}: {exc}") from exc
    return SweepSpec.from_dict(data, name=p.stem)


# -- the runs ------------------------------------------------------------
def _grid_axes(grid: Mapping[str, Any]) -> list[list[dict[str, Any]]]:
    axes = []
    for key, values in grid.items():
        if key == "zip":
            if not isinstance(values, Mapping) or not values:
                raise SweepError("sweep grid: zip needs a mapping of key: [values]")
            lengths = {k: len(v) for k, v in values.items() if isinstance(v, list)}
            if len(lengths) != len(values) or len(set(lengths.values())) != 1:
                raise SweepError(f"sweep grid: zip needs lists of one length, got {lengths}")
            n = next(iter(lengths.values()))
            axes.append([{k: v[i] for k, v in values.items()} for i in range(n)])
        elif isinstance(values, list) and values:
            axes.append([{key: v} for v in values])
        else:
            raise SweepError(f"sweep grid: {key} needs a non-empty list of values, got {values!r}")
    return axes


def _draws(mc: Mapping[str, Any]) -> list[dict[str, Any]]:
    try:
        runs, seed, keys = int(mc["runs"]), int(mc.get("seed", 0)), dict(mc["keys"])
    except (KeyError, TypeError, ValueError) as exc:
        raise SweepError(f"sweep monte_carlo: needs runs, keys (and seed): {exc}") from None
    if runs < 1 or not keys:
        raise SweepError("sweep monte_carlo: runs >= 1 and at least one key")
    rng = np.random.default_rng(seed)
    cols: dict[str, list[Any]] = {}
    for (
        key,
        dist,
    ) in keys.items():  # one key after the other: adding a key does not change the others'
        if not isinstance(dist, Mapping) or len(dist) != 1:
            raise SweepError(
                f"sweep monte_carlo: {key} needs one of uniform, normal, choice; got {dist!r}"
            )
        ((kind, args),) = dist.items()
        if kind == "uniform":
            cols[key] = [float(v) for v in rng.uniform(float(args[0]), float(args[1]), runs)]
        elif kind == "normal":
            cols[key] = [float(v) for v in rng.normal(float(args[0]), float(args[1]), runs)]
        elif kind == "choice":
            cols[key] = [args[int(i)] for i in rng.integers(0, len(args), runs)]
        else:
            raise SweepError(
                f"sweep monte_carlo: {key}: unknown distribution {kind!r} (uniform, normal, choice)"
            )
    return [{k: cols[k][i] for k in keys} for i in range(runs)]


def _set_key(fields: dict[str, Any], key: str, value: Any) -> None:
    head, _, rest = key.partition(".")
    if not rest:
        fields[head] = value
        return
    if head not in _SCENARIO_MAPPINGS:
        raise SweepError(
            f"sweep key {key!r}: {head!r} is not a scenario mapping "
            f"({', '.join(_SCENARIO_MAPPINGS)})"
        )
    if "." in rest and head != "controller_overrides":  # there: a plug-in's '<mode>.<name>'
        raise SweepError(f"sweep key {key!r}: one level below the scenario key only")
    cur = fields.get(head)
    if head == "disturbance" and isinstance(cur, str):
        from rrr3_sim.disturbance import named_disturbance

        cur = named_disturbance(cur)
    if cur is None and head == "disturbance":
        from rrr3_sim.plant import load_plant_config

        cur = dict(load_plant_config().disturbance)
    fields[head] = {**dict(cur or {}), rest: value}


def _plain(v: Any) -> Any:
    """v as plain YAML/JSON types (numpy scalars and tuples out)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    return v


def sweep_runs(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every run of ``spec``: dicts with run_index, run_id, swept ({key: value}), scenario
    (make_scenario keyword arguments) and resolved (its scenario.ResolvedScenario, what the run
    runs); every scenario is resolved here, so validated before any run (SweepError naming the
    run otherwise)."""
    points: list[dict[str, Any]] = [{}]
    if spec.grid:
        points = [
            dict(itertools.chain.from_iterable(d.items() for d in combo))
            for combo in itertools.product(*_grid_axes(spec.grid))
        ]
    if spec.monte_carlo:
        draws = _draws(spec.monte_carlo)
        points = [{**p, **d} for p in points for d in draws]
    runs = []
    for i, swept in enumerate(points):
        fields = copy.deepcopy(_plain(dict(spec.base)))
        for key, value in swept.items():
            _set_key(fields, key, _plain(value))
        try:
            resolved = resolve(fields)
        except _SCENARIO_ERRORS as exc:
            raise SweepError(f"sweep {spec.name!r}, run {i} ({swept}): {exc}") from None
        run_id = hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]
        runs.append({"run_index": i, "run_id": run_id, "swept": _plain(swept), "scenario": fields,
                     "resolved": resolved})
    ids = [r["run_id"] for r in runs]
    if len(set(ids)) != len(ids):
        raise SweepError(
            f"sweep {spec.name!r}: two runs have the same scenario (a repeated grid value?)"
        )
    return runs


def _cell(v: Any) -> Any:
    """A Parquet-friendly cell: scalars as they are, anything else as JSON text."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return json.dumps(_plain(v))


def run_sweep_row(run: Mapping[str, Any]) -> dict[str, Any]:
    """One row: the ROS-free closed loop of ``run['resolved']`` (one item of ``sweep_runs``;
    without it, ``run['scenario']`` resolved here) and its metrics; a plant stopped at a
    singularity gives diverged = True with the plant's message. ``run['engine']``:
    run_closed_loop's (default 'fast': compiled, equal to 'reference' to 1e-12;
    docs/robustness.md, section Speed)."""
    t0 = time.perf_counter()
    sc = run["resolved"] if "resolved" in run else resolve(run["scenario"])
    row: dict[str, Any] = {"run_index": int(run["run_index"]), "run_id": run["run_id"]}
    row.update({k: _cell(v) for k, v in run["swept"].items()})
    try:
        trace, m = run_closed_loop(sc, engine=run.get("engine", "fast"))
        steps = int(len(trace.t))
    except PlantStateError as exc:
        m = {k: None for k in METRIC_KEYS}
        m.update({"diverged": True, REASON_KEY: f"plant stopped: {exc}", "saturated_steps": None})
        steps = None
    for key in METRIC_KEYS + (REASON_KEY,):
        v = m.get(key)
        if isinstance(v, list):
            for j, x in enumerate(v, start=1):
                row[f"{key}_{j}"] = float(x)
        elif key in ("peak_torque_nm", "rms_torque_nm"):
            for j in (1, 2, 3):
                row[f"{key}_{j}"] = None
        else:
            row[key] = v
    for key in ("inertia_final", "inertia_convergence_s", "inertia_outside_fraction"):  # online IN
        row[key] = float(m[key]) if m.get(key) is not None else None
    row["steps"] = steps
    # a plug-in law's faults (its boundary's count; None for a built-in mode)
    row["law_faults"] = m.get("law_faults")
    # the engine that ran (a plant stop is raised by the reference: the fast engine hands such a
    # run to it)
    row["engine"] = m.get("engine", "reference")
    row["wall_s"] = time.perf_counter() - t0
    return row


# -- execution ------------------------------------------------------------
def _progress(total: int, enabled: bool | None) -> Any:
    from tqdm import tqdm

    enabled = sys.stderr.isatty() if enabled is None else enabled
    return tqdm(total=total, unit="run", disable=not enabled, dynamic_ncols=True)


def _local_results(runs: Sequence[Mapping[str, Any]], workers: int) -> Iterable[dict[str, Any]]:
    if workers == 1:
        for r in runs:
            yield run_sweep_row(r)
        return
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    try:
        futures = [pool.submit(run_sweep_row, r) for r in runs]
        for fut in concurrent.futures.as_completed(futures):
            yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _worker_init() -> None:
    """Pool workers leave SIGINT to the parent (which stops the sweep and keeps the rows done)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _dask_results(runs: Sequence[Mapping[str, Any]], scheduler: Any) -> Iterable[dict[str, Any]]:
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler, timeout="30s")
    try:
        futures = client.map(run_sweep_row, list(runs), pure=False)
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    finally:
        if client is not scheduler:
            client.close()


def _has_parts(folder: Path) -> bool:
    """True when ``folder`` holds rows written by an earlier run (``read_sweep``'s parts)."""
    return any((folder / PARTS_DIR).glob("*.parquet"))


def read_sweep(folder: str | Path) -> Any:
    """The rows written to ``folder`` so far (pandas DataFrame by run_index; empty if none)."""
    import pandas as pd

    folder = Path(folder)
    parts = sorted((folder / PARTS_DIR).glob("*.parquet"))
    if not parts:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df.drop_duplicates("run_id", keep="last").sort_values("run_index").reset_index(drop=True)


def _write_part(folder: Path, rows: list[dict[str, Any]]) -> None:
    import pandas as pd

    if not rows:
        return
    parts = folder / PARTS_DIR
    parts.mkdir(parents=True, exist_ok=True)
    name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
    tmp = parts / (name + ".tmp")
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    tmp.rename(parts / name)  # atomic: a half-written part is never read


def run_sweep(
    spec: SweepSpec | str | Path,
    output_dir: str | Path,
    *,
    workers: int = 0,
    scheduler: Any = None,
    progress: bool | None = None,
    figures: bool = True,
    chunk: int = 8,
    log: Callable[[str], None] = lambda _s: None,
    engine: str = "fast",
) -> Any:
    """Run a sweep into ``output_dir`` and return its rows (pandas DataFrame, by run_index).

    spec: SweepSpec, packaged name or YAML path; workers: local processes (0: os.cpu_count(); 1: in
    this process); scheduler: a dask.distributed scheduler address or Client (then workers is
    unused); progress: a tqdm bar (None: only on a terminal); figures: write the spec's figures;
    chunk: rows per Parquet part written while running (the resume granularity); engine: the
    closed loop's (run_closed_loop; 'fast' by default: the compiled loop equals the reference to
    1e-12, tests/test_fast_loop.py, and is ~10x faster). Rows whose run_id is already in
    ``output_dir`` are not run again. Writes ``<output_dir>/sweep.parquet``,
    ``spec.yaml`` and the figures. pandas is imported only once the runs are under way (a part to
    write, or the rows done before, when resuming): its import (~0.3 s) overlaps the workers'
    first runs instead of delaying them.
    """
    if engine not in ENGINES:
        raise SweepError(f"sweep: engine {engine!r} is not one of {ENGINES}")
    spec = spec if isinstance(spec, SweepSpec) else load_sweep_spec(spec)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = sweep_runs(spec)
    done_ids = set(read_sweep(out)["run_id"]) if _has_parts(out) else set()
    todo = [dict(r, engine=engine) for r in runs if r["run_id"] not in done_ids]
    where = (f"dask {scheduler}" if scheduler is not None
             else f"{workers or os.cpu_count()} local worker(s)")
    log(
        f"sweep {spec.name!r}: {len(runs)} runs, {len(runs) - len(todo)} already in {out}, "
        f"{len(todo)} to run ({where})"
    )
    (out / "spec.yaml").write_text(
        yaml.safe_dump(
            {
                "name": spec.name,
                "base": _plain(dict(spec.base)),
                "grid": _plain(dict(spec.grid)),
                "monte_carlo": _plain(spec.monte_carlo),
                "figures": _plain(list(spec.figures)),
            },
            sort_keys=False,
        )
    )
    if todo:
        results = (
            _dask_results(todo, scheduler)
            if scheduler is not None
            else _local_results(todo, workers or os.cpu_count() or 1)
        )
        pending: list[dict[str, Any]] = []
        bar = _progress(len(todo), progress)
        try:
            for row in results:
                pending.append(row)
                bar.update(1)
                if len(pending) >= chunk:
                    _write_part(out, pending)
                    pending = []
        finally:
            _write_part(out, pending)  # what finished is kept, also on SIGINT
            bar.close()
    index = {
        r["run_id"]: r["run_index"] for r in runs
    }  # this spec's order (a resumed row may come from another)
    df = read_sweep(out)
    df = df[df["run_id"].isin(index)].copy()
    df["run_index"] = df["run_id"].map(index).astype("int64")
    df = df.sort_values("run_index").reset_index(drop=True)
    tmp = out / (ROWS_FILE + ".tmp")
    df.to_parquet(tmp, index=False)
    tmp.rename(out / ROWS_FILE)
    if figures and spec.figures:
        from .sweep_plots import sweep_figures

        for path in sweep_figures(df, spec, out):
            log(f"figure {path}")
    n_div = int(df["diverged"].fillna(False).astype(bool).sum()) if len(df) else 0
    log(f"sweep {spec.name!r}: {len(df)} rows ({n_div} diverged) in {out / ROWS_FILE}")
    return df


# -- command line (ROS-free) ----------------------------------------------
def _plain_main(argv: Sequence[str]) -> int:
    """``python -m rrr3_study.sweep <spec> [-o folder] [--scheduler address] [--workers N]``."""
    parser = argparse.ArgumentParser(prog="python -m rrr3_study.sweep")
    parser.add_argument("spec")
    parser.add_argument("-o", "--output", type=Path, default=None)
    parser.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    parser.add_argument("--workers", type=int, default=0, help="local processes (0: CPU count)")
    parser.add_argument("--engine", default="fast", choices=ENGINES, help="closed-loop engine")
    args = parser.parse_args(list(argv))
    try:
        spec = load_sweep_spec(args.spec)
        run_sweep(
            spec,
            args.output or Path(spec.name),
            workers=args.workers,
            scheduler=args.scheduler,
            log=lambda s: print(s, file=sys.stderr),
            engine=args.engine,
        )
    except (SweepError, ScenarioError, OSError) as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(_plain_main(sys.argv[1:]))
