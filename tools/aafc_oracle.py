#!/usr/bin/env python3
"""The hindsight references over the online-IN study's 24 cases (docs/adaptive-afc.md,
"References that know the best IN in hindsight").

For every case of the study's five specs (aafc_payload, aafc_frequency_20, aafc_frequency_40,
aafc_undisturbed, aafc_sensors) and the starts 0.05 and 0.1: the best fixed IN of the case (the
specs' flrac_afc runs), flrac_aafc's RMS (the shipped tuner, the specs' options), and flrac_aafc
with ``aafc_estimator: schedule``: the start for K samples, then the case's best fixed IN, for
each K of --steps, and with ``aafc_estimator: climb``: the fastest climb the contraction argument
admits with the specs' options (the first stair of 6 samples, then x2 per 4 samples), stopped at
the best fixed IN. Ratios to the best fixed RMS; within 20 % is the study's criterion.

    python tools/aafc_oracle.py [--steps 4,8,12,18] [--out oracle.json]
(from a built workspace: . tools/env.sh). One process; about 5 minutes here.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections import defaultdict

from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import make_scenario
from rrr3_study.sweep import load_sweep_spec, sweep_runs

SPECS = ("aafc_payload", "aafc_frequency_20", "aafc_frequency_40", "aafc_undisturbed",
         "aafc_sensors")
STARTS = (0.05, 0.1)
IN_KEY = "controller_overrides.afc_inertia"


def _rms(fields: dict) -> float:
    _, m = run_closed_loop(make_scenario(**fields), engine="fast")
    return float("nan") if m.get("diverged") else float(m["rms_pos_err_m"])


def main() -> None:
    """Run the cases (module docstring); print one JSON row per run and the counts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="4,8,12,18", help="the schedule's K values")
    ap.add_argument("--out", default="", help="write the rows as JSON here")
    a = ap.parse_args()
    ks = [int(k) for k in a.steps.split(",")]
    rows, t0 = [], time.time()
    for name in SPECS:
        cases: dict = defaultdict(dict)
        for r in sweep_runs(load_sweep_spec(name)):
            sw = dict(r["swept"])
            key = (sw.pop("mode"), sw.pop(IN_KEY))
            cases[json.dumps(sw, sort_keys=True)][key] = r["scenario"]
        for case, runs in cases.items():
            fixed = {in0: _rms(f) for (mode, in0), f in runs.items() if mode == "flrac_afc"}
            fixed = {k: v for k, v in fixed.items() if v == v}  # diverged: nan
            best_in = min(fixed, key=lambda k: fixed[k])
            best = fixed[best_in]
            for start in STARTS:
                f = runs[("flrac_aafc", start)]
                row = {"spec": name, "case": json.loads(case), "start": start,
                       "best_in": best_in, "best_rms_m": best, "aafc": _rms(f) / best}
                for k in ks:
                    g = copy.deepcopy(f)
                    g["controller_overrides"].update(aafc_estimator="schedule",
                                                     aafc_schedule_steps=k,
                                                     aafc_schedule_inertia=best_in)
                    row[f"schedule_{k}"] = _rms(g) / best
                g = copy.deepcopy(f)
                g["controller_overrides"].update(aafc_estimator="climb",
                                                 aafc_schedule_inertia=best_in)
                row["climb"] = _rms(g) / best
                rows.append(row)
                print(json.dumps(row), flush=True)
    for col in ["aafc", "climb"] + [f"schedule_{k}" for k in ks]:
        within = sum(1 for r in rows if r[col] <= 1.2)
        print(f"{col}: {within} of {len(rows)} within 20 % of the best fixed IN")
    print(f"took {time.time() - t0:.0f} s")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
