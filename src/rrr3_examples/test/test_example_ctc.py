"""example_ctc, the example plug-in: found through its entry point, selected by its mode name in
the ROS-free closed loop (the reference engine runs it, the metrics say so), its own parameters
reach it, and it tracks the butterfly."""

from __future__ import annotations

import numpy as np
import pytest

from rrr3_control.controllers import CONTROLLERS, PluginController, make_controller
from rrr3_control.errors import ControlConfigError
from rrr3_control.registry import check_mode, is_afc_mode, mode_names
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.errors import ScenarioError
from rrr3_study.scenario import resolve


def _run(mode: str, disturbance: str = "none", **overrides: object) -> dict:
    _, metrics = run_closed_loop({"mode": mode, "duration": 1.0, "disturbance": disturbance,
                                  "controller_overrides": overrides})
    return metrics


def test_it_is_discovered_through_its_entry_point():
    assert "example_ctc" in mode_names()
    law = check_mode("example_ctc")
    assert law.distribution.replace("-", "_") == "rrr3_examples"  # metadata: rrr3-examples
    assert law.entry_point == "example_ctc = rrr3_examples.example_ctc:LAW"
    assert not law.builtin and law.compiled is None and not is_afc_mode("example_ctc")
    assert "example_ctc" not in CONTROLLERS  # the compiled step serves the built-ins only
    schema = law.schema()
    assert schema is not None and schema.source == "rrr3_examples/config/example_ctc.yaml"
    assert law.parameters() == {"kp": (400.0, 400.0, 400.0), "kd": (40.0, 40.0, 40.0)}


def test_make_controller_puts_it_behind_the_boundary():
    from rrr3_model.model import Rrr3Model

    ctl = make_controller("example_ctc", Rrr3Model(), params={"kp": (1.0, 2.0, 3.0),
                                                             "kd": (4.0, 5.0, 6.0)})
    assert isinstance(ctl, PluginController) and ctl.mode == "example_ctc"
    np.testing.assert_array_equal(ctl.law.kp, [1.0, 2.0, 3.0])
    with pytest.raises(ControlConfigError, match="no run-time switch"):
        ctl.switch_mode("rac")


def test_the_closed_loop_runs_it_on_the_reference_engine_and_it_tracks():
    """Undisturbed butterfly, 1 s from the path: far below a millimetre, and closer than RAC
    (joint-space gains w = 20 rad/s against the Cartesian 60/40)."""
    ctc, rac = _run("example_ctc"), _run("rac")
    assert ctc["engine"] == "reference"
    assert "mode 'example_ctc' is a plug-in law" in ctc["engine_fallback"], ctc
    assert rac["engine"] == "fast" and rac["engine_fallback"] == "" and "law_faults" not in rac
    assert ctc["law_faults"] == 0 and ctc["law_fault"] == "" and not ctc["diverged"]
    assert ctc["rms_pos_err_m"] < 1e-5 and ctc["max_pos_err_m"] < 1e-5, ctc
    assert ctc["rms_pos_err_m"] < rac["rms_pos_err_m"], (ctc, rac)
    assert ctc["saturated_steps"] == 0


def test_its_parameters_come_from_the_scenario():
    """controller_overrides 'example_ctc.<name>' reach the law: lower gains track the
    harmonically disturbed path worse; an unknown name or a bad value is refused by name."""
    stiff = _run("example_ctc", "harmonic")
    soft = _run("example_ctc", "harmonic", **{"example_ctc.kp": [100, 100, 100],
                                               "example_ctc.kd": [20, 20, 20]})
    assert stiff["rms_pos_err_m"] < 2e-3 and soft["rms_pos_err_m"] > 1.3 * stiff["rms_pos_err_m"]
    assert resolve({"mode": "example_ctc", "controller_overrides": {"example_ctc.kp": [1, 2, 3]}}
                   ).law_params["kp"] == (1.0, 2.0, 3.0)
    with pytest.raises(ScenarioError, match=r"unknown parameter\(s\) \['kq'\].*known: \['kd', "):
        resolve({"mode": "example_ctc", "controller_overrides": {"example_ctc.kq": 1.0}})
    with pytest.raises(ScenarioError, match=r"kp: .* is outside \[0.0, "):
        resolve({"mode": "example_ctc", "controller_overrides": {"example_ctc.kp": [-1, 0, 0]}})
    # a built-in run checks another mode's keys but leaves them to that mode
    assert resolve({"mode": "rac", "controller_overrides": {"example_ctc.kp": [1, 2, 3]}}
                   ).law_params == {}
    with pytest.raises(ScenarioError, match="valid modes"):
        resolve({"mode": "rac", "controller_overrides": {"pid.kp": 1.0}})
