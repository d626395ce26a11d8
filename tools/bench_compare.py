#!/usr/bin/env python3
"""Paired benchmark: this tree against a git revision, in one run, alternating.

    python tools/bench_compare.py --baseline REV [--rounds 3] bench/bench_plant.py \
        bench/bench_sweep.py --keys plant_rtf,plant_rtf_with_sensors,sweep_sim_s_per_wall_s

The machine's speed drifts by tens of percent over minutes (a firecracker microVM on a shared
host), so two ``make bench`` runs minutes apart disagree more than the change being measured. This
runs each given bench script of both trees in turn, ``--rounds`` times (now, baseline, now, ...),
each script from its own tree (the baseline is exported with ``git archive`` into a temporary
folder; its scripts import its own src/ packages, as every bench script does), and keeps per key
the best value of each tree (the largest for keys named ``*rtf*`` or ``*per_s*``, else the
smallest), so that both trees get the same chance at the machine's quiet moments. Writes
``results/bench/compare.json``: per key the two best values, their ratio (now / baseline) and
every round's values, the rounds' times and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from bench_results import better  # noqa: E402  (tools/ is not a package)


def _export(rev: str, dest: Path) -> Path:
    """The tree of git revision rev (src/, bench/, tools/) extracted under dest; returns dest."""
    archive = dest / "tree.tar"
    with open(archive, "wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src", "bench",
                        "tools"], stdout=fh, check=True, timeout=120)
    with tarfile.open(archive) as tar:
        tar.extractall(dest)
    return dest


def _run(tree: Path, script: str, out: Path, timeout: float) -> dict[str, Any]:
    """Run ``tree/script --out out`` (its own interpreter) and return the keys it wrote."""
    out.unlink(missing_ok=True)
    res = subprocess.run([sys.executable, str(tree / script), "--out", str(out)], cwd=str(tree),
                         capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        raise SystemExit(f"bench_compare: {tree / script} failed:\n{res.stderr[-3000:]}")
    return json.loads(out.read_text())


def _summary(values: dict[str, dict[str, list[float]]]) -> dict[str, Any]:
    """Per key: each tree's best value (``bench_results.better``), their ratio now / baseline,
    the rounds."""
    result: dict[str, Any] = {}
    for k, v in values.items():
        pick = better(k)
        now, base = pick(v["now"]), pick(v["baseline"])
        result[k] = {"now": now, "baseline": base, "ratio": round(now / base, 3) if base else None,
                     "rounds": v}
    return result


def main() -> None:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scripts", nargs="*", help="bench scripts, paths relative to the tree root")
    ap.add_argument("--baseline", help="git revision to compare with")
    ap.add_argument("--keys", default="", help="comma-separated numeric keys to compare")
    ap.add_argument("--summarise", metavar="JSON",
                    help="only recompute the best values and ratios of a compare.json (in place)")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each script per tree")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per script run")
    ap.add_argument("--out", default=str(ROOT / "results/bench/compare.json"))
    args = ap.parse_args()
    if args.summarise:
        path = Path(args.summarise)
        old = json.loads(path.read_text())
        meta = old.pop("compare_meta")
        new = _summary({k: v["rounds"] for k, v in old.items()})
        new["compare_meta"] = meta
        path.write_text(json.dumps(new, indent=2) + "\n")
        print(json.dumps({k: {kk: v[kk] for kk in ("now", "baseline", "ratio")}
                          for k, v in new.items() if k != "compare_meta"}, indent=2))
        return
    if not (args.scripts and args.baseline and args.keys):
        ap.error("scripts, --baseline and --keys are required (or --summarise)")
    keys = [k for k in args.keys.split(",") if k]
    values: dict[str, dict[str, list[float]]] = {k: {"now": [], "baseline": []} for k in keys}
    times = []
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        trees = {"now": ROOT, "baseline": _export(args.baseline, tmp_path)}
        for r in range(args.rounds):
            for name, tree in trees.items():
                t0 = time.strftime("%H:%M:%S", time.gmtime())
                got: dict[str, Any] = {}
                for script in args.scripts:
                    got.update(_run(tree, script, tmp_path / f"{name}.json", args.timeout))
                for k in keys:
                    if not isinstance(got.get(k), (int, float)):
                        raise SystemExit(f"bench_compare: {name} tree gave no number for {k!r}")
                    values[k][name].append(float(got[k]))
                times.append({"round": r, "tree": name, "start_utc": t0})
                print(f"round {r} {name}: " + ", ".join(f"{k} {got[k]:.4g}" for k in keys),
                      flush=True)
    result = _summary(values)
    result["compare_meta"] = {
        "baseline": args.baseline, "scripts": args.scripts, "rounds": args.rounds,
        "times": times, "loadavg_1min_start_end": [round(load0[0], 2),
                                                   round(os.getloadavg()[0], 2)],
        "cpus": os.cpu_count(),
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: {kk: v[kk] for kk in ("now", "baseline", "ratio")}
                      for k, v in result.items() if k != "compare_meta"}, indent=2))


if __name__ == "__main__":
    main()
