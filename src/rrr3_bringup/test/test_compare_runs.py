"""The compare executable on a bag and a scenario together (in-process ``main``): the bag's row
holds the report's metrics of the bag (checked against the values computed from its known
signals, test_report), the scenario's those of the same scenario run alone; one table in three
formats and the overlay figures. A bad input exits 2 with an error naming it, before any run and
without output."""

from __future__ import annotations

import csv
import json

import numpy as np
from test_report import _check, _expected, _signals, _write_bag

from rrr3_bringup.compare import main
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import resolve

PLANT_SAT = (300, 301, 302)


def test_a_bag_and_a_scenario_side_by_side(tmp_path, capsys):
    sig = _signals()
    bag = tmp_path / "cell_run"
    _write_bag(bag, sig, plant_sat=PLANT_SAT)
    out = tmp_path / "cmp"
    argv = ["compare", str(bag), "demo:rac", "-o", str(out), "--ros-args", "-p", "duration:=0.2",
            "-p", "prefix:=mixed"]
    assert main(argv) == 0
    table = json.loads((out / "comparison.json").read_text())
    rows = {r["label"]: r for r in csv.DictReader((out / "comparison.csv").open())}
    assert list(table) == list(rows) == ["cell_run", "demo:rac"]

    _check(table["cell_run"], _expected(sig, plant_sat=PLANT_SAT))
    b = rows["cell_run"]
    assert (b["kind"], b["engine"], b["mode"], b["verdict"], b["steps"]) == (
        "bag", "graph", "flrac_afc", "ok", "900")
    assert np.isclose(float(b["rms_pos_err_m"]), _expected(sig)["rms_pos_err_m"], rtol=1e-12)
    assert table["cell_run"]["data_complete"] is True

    _trace, alone = run_closed_loop(resolve("demo", mode="rac", duration=0.2))
    s = rows["demo:rac"]
    assert (s["kind"], s["engine"], s["mode"], s["steps"]) == ("scenario", "fast", "rac", "200")
    for key in ("rms_pos_err_m", "max_pos_err_m", "rms_phi_err_rad", "dist_rms_nm"):
        assert float(s[key]) == alone[key] == table["demo:rac"][key], key
    assert s["diverged"] == "False" and s["verdict"] == "ok"

    for name in ("error", "torques", "path", "disturbance"):
        assert (out / f"mixed_{name}.png").stat().st_size > 10_000, name
    printed = capsys.readouterr().out
    assert "| cell_run |" in printed and "| demo:rac |" in printed
    assert printed == (out / "comparison.md").read_text() + "\n"


def test_bad_inputs_exit_2_before_any_run(tmp_path, capfd):
    bag = tmp_path / "bag"
    _write_bag(bag, _signals())
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "never"
    cases = ((["no_such_scenario"], "no scenario 'no_such_scenario'"),
             ([str(bag), "demo:pid"], "unknown controller mode 'pid'"),
             ([f"{bag}:rac"], "a bag takes no mode"),
             (["demo:rac", "demo:rac"], "same label 'demo:rac'"),
             (["demo", str(empty)], str(empty)))
    for inputs, named in cases:
        capfd.readouterr()
        assert main(["compare", *inputs, "-o", str(out)]) == 2, inputs
        err = capfd.readouterr().err
        assert "[ERROR]" in err and named in err, (inputs, err)
        assert "Traceback" not in err
        assert not out.exists()
    assert main(["compare", str(bag), "--label", "a", "--label", "b", "-o", str(out)]) == 2
