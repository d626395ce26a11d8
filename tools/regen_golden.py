"""The golden results: pinned metrics of the ROS-free closed loop, checked by tests/test_golden.py.

    make golden                           # regenerate tests/golden/*.json, print what changed
    python tools/regen_golden.py          # the same
    python tools/regen_golden.py --check  # only compare (both engines), list the differences

Four files in tests/golden/, one per group: ``reproduction.json`` (the paper's six runs, the
modes of ``reproduce`` x ``closed_loop.PAPER_DISTURBANCES``, the path's duration), ``demo.json``
(the packaged ``demo`` scenario), ``robustness.json`` (points of the shipped payload, accelerometer
noise and model-mismatch sweeps) and ``adaptive_afc.json`` (points of the shipped aafc_* sweeps:
the online IN from two starts, a payload, a noisy accelerometer; a fixed IN that diverges). Each
case records the scenario keys it runs, the number of steps recorded and the metrics dict of
``run_closed_loop`` (the engine fields left out: they say which loop ran, not what it gave).

A check compares floats at ``RTOL`` relative (no absolute slack: 0.0 stays 0.0), and integers,
booleans, strings and None exactly. Regenerating runs each case with both engines; when the engines
differ from each other beyond ``RTOL`` it writes nothing and exits 1 (the golden values are the
reference engine's). Exit codes: 0 written or equal, 1 engines apart (regenerate) or differences
(--check).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
GOLDEN_DIR = ROOT / "tests" / "golden"
#: Relative tolerance of a float against its golden value.
RTOL = 1e-9
#: The closed loop's engines compared with the golden values (rrr3_study.fast_loop.ENGINES).
ENGINES = ("fast", "reference")
#: Keys of the metrics dict that name the loop that ran, not a result: not pinned.
ENGINE_KEYS = ("engine", "engine_fallback")
#: The modes of the paper's reproduction (rrr3_bringup.reproduce.MODES; the test checks they agree).
PAPER_MODES = ("rac", "flrac", "flrac_afc")


@dataclass(frozen=True)
class Case:
    """One pinned run: a paper run (mode, disturbance), a packaged scenario (name) or a point of a
    shipped sweep (spec name and the swept values that pick its run; ``run_index`` picks a Monte
    Carlo draw)."""

    kind: str  # 'paper' | 'scenario' | 'sweep'
    fields: Mapping[str, Any] = field(default_factory=dict)
    sweep: str = ""
    pick: Mapping[str, Any] = field(default_factory=dict)


def _sweep(name: str, **pick: Any) -> Case:
    return Case("sweep", sweep=name, pick=pick)


#: group -> (what the group pins, {case name: Case}); one JSON file per group.
GROUPS: dict[str, tuple[str, dict[str, Case]]] = {
    "reproduction": (
        "The paper's six runs (the modes of reproduce x the disturbances none and harmonic, the "
        "path's duration), ROS-free: the numbers the reproduction table reports.",
        {
            f"{m}/{d}": Case("paper", {"mode": m, "disturbance": d})
            for m in PAPER_MODES
            for d in ("none", "harmonic")
        },
    ),
    "demo": (
        "The packaged demo scenario (make demo's run: FLRAC-AFC, harmonic disturbance, 5 s), "
        "ROS-free.",
        {"demo": Case("scenario", {"name": "demo"})},
    ),
    "robustness": (
        "Points of the shipped robustness sweeps (config/sweeps): +100 % payload, accelerometer "
        "noise, one model-mismatch Monte Carlo draw.",
        {
            "payload/flrac/8kg": _sweep(
                "payload", mode="flrac", **{"plant_robot_overrides.payload_mass": 8.0}
            ),
            "payload/flrac_afc/8kg": _sweep(
                "payload", mode="flrac_afc", **{"plant_robot_overrides.payload_mass": 8.0}
            ),
            "accelerometer_noise/flrac_afc/0.01": _sweep(
                "accelerometer_noise",
                mode="flrac_afc",
                **{"sensor_overrides.accelerometer_noise_density": 0.01},
            ),
            "model_mismatch_mc/run_23": _sweep("model_mismatch_mc", run_index=23),
        },
    ),
    "adaptive_afc": (
        "Points of the shipped adaptive-AFC sweeps (config/sweeps/aafc_*): the online IN "
        "(flrac_aafc) from a low and a high start, with a payload, with a noisy accelerometer; "
        "the fixed IN 1.0 (flrac_afc), which diverges where the online IN from 1.0 does not.",
        {
            "aafc_payload/flrac_aafc/in_0.1/0kg": _sweep(
                "aafc_payload",
                mode="flrac_aafc",
                **{
                    "controller_overrides.afc_inertia": 0.1,
                    "plant_robot_overrides.payload_mass": 0.0,
                },
            ),
            "aafc_payload/flrac_aafc/in_1.0/0kg": _sweep(
                "aafc_payload",
                mode="flrac_aafc",
                **{
                    "controller_overrides.afc_inertia": 1.0,
                    "plant_robot_overrides.payload_mass": 0.0,
                },
            ),
            "aafc_payload/flrac_aafc/in_0.1/8kg": _sweep(
                "aafc_payload",
                mode="flrac_aafc",
                **{
                    "controller_overrides.afc_inertia": 0.1,
                    "plant_robot_overrides.payload_mass": 8.0,
                },
            ),
            "aafc_payload/flrac_afc/in_1.0/0kg": _sweep(
                "aafc_payload",
                mode="flrac_afc",
                **{
                    "controller_overrides.afc_inertia": 1.0,
                    "plant_robot_overrides.payload_mass": 0.0,
                },
            ),
            "aafc_sensors/flrac_aafc/in_0.1/accelerometer_0.03": _sweep(
                "aafc_sensors",
                mode="flrac_aafc",
                **{
                    "controller_overrides.afc_inertia": 0.1,
                    "sensor_overrides.accelerometer_noise_density": 0.03,
                },
            ),
        },
    ),
}


def case_ids() -> list[tuple[str, str]]:
    """Every (group, case name), in file order."""
    return [(g, name) for g, (_, cases) in GROUPS.items() for name in cases]


def scenario_of(case: Case) -> tuple[Any, dict[str, Any]]:
    """(Scenario, the record's description of it: the scenario keys, or the sweep point)."""
    from rrr3_study.scenario import make_scenario, resolve_scenario

    if case.kind == "paper":
        f = dict(case.fields)
        return make_scenario(**f, name=f"{f['mode']}/{f['disturbance']}"), {"scenario": f}
    if case.kind == "scenario":
        return resolve_scenario(case.fields["name"]), {"scenario": dict(case.fields)}
    from rrr3_study.sweep import load_sweep_spec, sweep_runs

    pick = dict(case.pick)
    index = pick.pop("run_index", None)
    runs = [
        r
        for r in sweep_runs(load_sweep_spec(case.sweep))
        if (index is None or r["run_index"] == index)
        and all(r["swept"].get(k) == v for k, v in pick.items())
    ]
    if len(runs) != 1:
        raise LookupError(
            f"golden: sweep {case.sweep!r} has {len(runs)} runs matching {dict(case.pick)}, "
            "not one (the shipped spec changed? pick another point and regenerate)"
        )
    run = runs[0]
    desc = {"sweep": case.sweep, "run_index": run["run_index"], "swept": run["swept"],
            "scenario": run["scenario"]}
    return make_scenario(**run["scenario"]), desc


def run_case(case: Case, engine: str) -> dict[str, Any]:
    """The case's record run by ``engine``: its description, steps, metrics (engine keys out) and,
    under 'ran', the metrics' engine keys (when the closed loop reports them)."""
    from rrr3_study.closed_loop import run_closed_loop

    sc, desc = scenario_of(case)
    trace, m = run_closed_loop(sc, engine=engine)
    ran = {k: m[k] for k in ENGINE_KEYS if k in m}
    metrics = {k: v for k, v in m.items() if k not in ENGINE_KEYS}
    return {**desc, "steps": int(len(trace.t)), "metrics": metrics, "ran": ran}


def differences(
    golden: Any, actual: Any, where: str = "", rtol: float = RTOL, was: str = "golden"
) -> list[str]:
    """Where ``actual`` departs from ``golden``: floats beyond ``rtol`` relative, anything else
    unequal (types: a float and an int are both numbers; a bool is not a number here); ``was``
    names the golden side in the lines."""
    if isinstance(golden, dict) and isinstance(actual, dict):
        out = []
        for k in golden.keys() | actual.keys():
            if k not in actual:
                out.append(f"{where}.{k}: missing ({was} {golden[k]!r})")
            elif k not in golden:
                out.append(f"{where}.{k}: new ({actual[k]!r})")
            else:
                out += differences(golden[k], actual[k], f"{where}.{k}", rtol, was)
        return sorted(out)
    if isinstance(golden, list) and isinstance(actual, list):
        if len(golden) != len(actual):
            return [f"{where}: {len(actual)} values, {was} {len(golden)}"]
        return [d for i, (g, a) in enumerate(zip(golden, actual, strict=True))
                for d in differences(g, a, f"{where}[{i}]", rtol, was)]
    if _is_float(golden) or _is_float(actual):
        if not (_is_number(golden) and _is_number(actual)):
            return [f"{where}: {actual!r}, {was} {golden!r}"]
        g, a = float(golden), float(actual)
        if g == a or (math.isnan(g) and math.isnan(a)):
            return []
        rel = abs(a - g) / abs(g) if g != 0.0 else math.inf
        return [] if rel <= rtol else [f"{where}: {a!r}, {was} {g!r} (relative {rel:.3g})"]
    if type(golden) is not type(actual) or golden != actual:
        return [f"{where}: {actual!r}, {was} {golden!r}"]
    return []


def largest_relative_gap(a: Any, b: Any) -> float:
    """The largest relative difference between the floats of two equal-shaped records (0.0 when
    every float is equal; inf when a float is nonzero in one and 0.0 in the other)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return max((largest_relative_gap(a[k], b[k]) for k in a.keys() & b.keys()), default=0.0)
    if isinstance(a, list) and isinstance(b, list):
        return max((largest_relative_gap(x, y) for x, y in zip(a, b, strict=False)), default=0.0)
    if _is_float(a) and _is_number(b):
        x, y = float(a), float(b)
        return 0.0 if x == y else (abs(x - y) / abs(x) if x != 0.0 else math.inf)
    return 0.0


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_float(v: Any) -> bool:
    return isinstance(v, float)


def golden_file(group: str) -> Path:
    """The JSON file of a group."""
    return GOLDEN_DIR / f"{group}.json"


def load_golden(group: str) -> dict[str, Any]:
    """A group's file: {"about": str, "rtol": float, "cases": {name: record}}."""
    return json.loads(golden_file(group).read_text())


def pinned(record: Mapping[str, Any]) -> dict[str, Any]:
    """What a record pins (everything but the engine that ran it)."""
    return {k: v for k, v in record.items() if k != "ran"}


#: {group: {case: {engine: record}}}
Runs = dict[str, dict[str, dict[str, dict[str, Any]]]]


def _compute(engines: Sequence[str], log: Callable[[str], None]) -> Runs:
    """Every case run by each of ``engines``."""
    out: Runs = {}
    for group, (_, cases) in GROUPS.items():
        out[group] = {}
        for name, case in cases.items():
            out[group][name] = {}
            for engine in engines:
                t0 = time.perf_counter()
                out[group][name][engine] = run_case(case, engine)
                log(f"  {group}: {name} ({engine}) {time.perf_counter() - t0:.2f} s")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate (default) or check (--check) the golden files; see the module docstring."""
    ap = argparse.ArgumentParser(description="regenerate or check tests/golden/*.json")
    ap.add_argument("--check", action="store_true", help="only compare, write nothing")
    ap.add_argument("--engine", choices=ENGINES + ("both",), default="both",
                    help="the engines run by --check (regenerating runs both)")
    ap.add_argument("-q", "--quiet", action="store_true", help="no per-run lines")
    a = ap.parse_args(argv)
    write = not a.check
    engines = ENGINES if write or a.engine == "both" else (a.engine,)

    def log(line: str) -> None:
        if not a.quiet:
            print(line, flush=True)

    runs = _compute(engines, log)
    rc = 0
    if write:
        apart = [
            f"{group}: {name}: fast vs reference: {d}"
            for group, cases in runs.items()
            for name, by in cases.items()
            for d in differences(pinned(by["reference"]), pinned(by["fast"]))
        ]
        gap = max(
            largest_relative_gap(pinned(by["reference"]), pinned(by["fast"]))
            for cases in runs.values()
            for by in cases.values()
        )
        if apart:
            print("\n".join(apart))
            print(f"golden: the engines differ beyond {RTOL:g} relative (largest {gap:.3g}); "
                  "nothing written")
            return 1
        print(f"golden: fast and reference agree; largest relative difference {gap:.3g}")
        GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
        changed = 0
        for group, cases in runs.items():
            path = golden_file(group)
            old = load_golden(group)["cases"] if path.is_file() else {}
            new = {name: pinned(by["reference"]) for name, by in cases.items()}
            for name in sorted(old.keys() | new.keys()):
                if name not in new:
                    print(f"{group}: {name}: removed")
                elif name not in old:
                    print(f"{group}: {name}: added")
                else:
                    for d in differences(old[name], new[name], rtol=0.0, was="was"):
                        print(f"{group}: {name}{d}")
                        changed += 1
            doc = {"about": GROUPS[group][0], "rtol": RTOL, "cases": new}
            path.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"golden: {len(runs)} files written in {GOLDEN_DIR}, {changed} values changed")
        return 0
    for group, cases in runs.items():
        path = golden_file(group)
        if not path.is_file():
            print(f"{group}: {path} missing (make golden)")
            rc = 1
            continue
        golden = load_golden(group)["cases"]
        for name in sorted(golden.keys() - cases.keys()):
            print(f"{group}: {name}: in the file, no longer a case")
            rc = 1
        for name, by in cases.items():
            if name not in golden:
                print(f"{group}: {name}: a case not in the file")
                rc = 1
                continue
            for engine, record in by.items():
                for d in differences(golden[name], pinned(record)):
                    print(f"{group}: {name} ({engine}){d}")
                    rc = 1
    print("golden: " + ("differences above" if rc else f"every case equal to {RTOL:g} relative"))
    return rc


if __name__ == "__main__":
    sys.exit(main())
