"""Two built-in modes and the example plug-in side by side from scenarios (rrr3_study.compare):
every number of the written table equals that of the same scenario run alone and measured apart
(rrr3_study.metrics on the run's own trace, and the RMS and max computed here from its arrays);
the engine column says which engine ran each; the overlay figures are written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.compare import compare, write_comparison
from rrr3_study.metrics import tracking_metrics
from rrr3_study.scenario import resolve

DURATION = 0.2  # [s] simulated
EXAMPLE = Path(__file__).resolve().parents[1] / "scenarios" / "example_ctc.yaml"
#: label -> (input, its scenario source, its mode override)
INPUTS = {"undisturbed:rac": ("undisturbed:rac", "undisturbed", "rac"),
          "undisturbed:flrac": ("undisturbed:flrac", "undisturbed", "flrac"),
          "example_ctc": (str(EXAMPLE), str(EXAMPLE), "")}


def _alone(source: str, mode: str) -> dict:
    """The scenario run alone; its metrics computed apart from the run's own."""
    changes: dict[str, object] = {"duration": DURATION, **({"mode": mode} if mode else {})}
    trace, own = run_closed_loop(resolve(source, None, **changes))
    m = tracking_metrics(trace.t, trace.desired_pose, trace.actual_pose, trace.torque,
                         trace.saturated, disturbance=trace.disturbance)
    exy = np.hypot(*(trace.desired_pose[:, :2] - trace.actual_pose[:, :2]).T)
    by_hand = {"rms_pos_err_m": float(np.sqrt(np.mean(exy ** 2))), "max_pos_err_m": exy.max(),
               "rms_torque_nm": np.sqrt(np.mean(trace.torque ** 2, axis=0))}
    return {"metrics": m, "by_hand": by_hand, "engine": own["engine"], "steps": len(trace.t)}


def test_two_modes_and_the_plugin_side_by_side(tmp_path):
    comparison = compare([i for i, _s, _m in INPUTS.values()], duration=DURATION)
    files = write_comparison(comparison, tmp_path)
    rows = {r["label"]: r for r in csv.DictReader((tmp_path / "comparison.csv").open())}
    table = json.loads((tmp_path / "comparison.json").read_text())
    assert list(rows) == list(INPUTS) == list(table)
    for label, (_text, source, mode) in INPUTS.items():
        alone, row = _alone(source, mode), rows[label]
        for key in ("rms_pos_err_m", "max_pos_err_m", "rms_phi_err_rad", "saturated_steps"):
            assert float(row[key]) == float(alone["metrics"][key]), (label, key)
            assert table[label][key] == alone["metrics"][key], (label, key)
        for j in range(3):
            assert float(row[f"rms_torque_nm_{j + 1}"]) == alone["metrics"]["rms_torque_nm"][j]
            assert float(row[f"peak_torque_nm_{j + 1}"]) == alone["metrics"]["peak_torque_nm"][j]
        for key, value in alone["by_hand"].items():
            assert np.allclose(table[label][key], value, rtol=1e-12, atol=0), (label, key)
        assert row["engine"] == alone["engine"] == table[label]["engine"]
        assert int(row["steps"]) == alone["steps"] == round(DURATION / 1e-3)
        assert row["verdict"] == "ok" and row["kind"] == "scenario"
    assert [rows[k]["engine"] for k in INPUTS] == ["fast", "fast", "reference"]
    assert rows["example_ctc"]["mode"] == "example_ctc"
    assert table["example_ctc"]["law_faults"] == 0
    assert len({rows[k]["rms_pos_err_m"] for k in INPUTS}) == 3  # three runs, not one thrice
    md = (tmp_path / "comparison.md").read_text()
    assert all(f"| {label} |" in md for label in INPUTS)
    assert "example_ctc: the fast engine does not cover this run" in md
    for name in ("error", "torques", "path", "disturbance"):  # example_ctc.yaml: harmonic
        png = tmp_path / f"compare_{name}.png"
        assert png in files
        img = mpimg.imread(png)
        assert img.ndim == 3 and img.shape[0] > 200 and img.std() > 0.01
