"""A plug-in that raises, returns NaN, a torque of the wrong shape or no output at all is caught
at the boundary (rrr3_control.controllers.PluginController): each such sample is counted, says
why in its message, and sends the torque held safe (the last good one, or zeros with
plugin_fault_torque: zero); the run's metrics carry the count. The law is test/faulty_law.py,
registered at run time through the entry-point list."""

from __future__ import annotations

import faulty_law
import numpy as np
import pytest

from rrr3_control.controllers import ActuatorSample, load_controller_config, make_controller
from rrr3_control.errors import PluginError
from rrr3_control.registry import check_mode, mode_names
from rrr3_control.trajectory import Setpoint
from rrr3_study.closed_loop import run_closed_loop

GOOD = faulty_law.GOOD_TORQUE
FAULTY = sorted(faulty_law.FAULTS)


@pytest.fixture
def faulty(register_plugin):
    register_plugin("faulty", "faulty_law:LAW")
    return "faulty"


def _run(overrides: dict | None = None) -> tuple:
    return run_closed_loop({"mode": "faulty", "duration": 0.02, "disturbance": "none",
                            "controller_overrides": overrides or {}})


@pytest.mark.usefixtures("faulty")
def test_each_fault_is_counted_and_the_last_good_torque_held():
    trace, m = _run()
    assert len(trace.t) == 20 and m["engine"] == "reference"
    assert m["law_faults"] == len(FAULTY) == 4, m
    assert m["law_fault"].startswith("plug-in law 'faulty' raised ZeroDivisionError: the law "
                                     "divided by zero on purpose; last good torque held"), m
    # every sample sent a finite torque: the law's where it answered, the last good one (equal
    # here) where it failed
    assert np.all(np.isfinite(trace.torque))
    np.testing.assert_array_equal(trace.torque, np.tile(GOOD, (20, 1)))
    assert not np.isnan(trace.estimated_pose[0]).any()


@pytest.mark.usefixtures("faulty")
def test_zero_torque_on_a_fault_when_asked():
    trace, m = _run({"plugin_fault_torque": "zero"})
    assert m["law_faults"] == 4 and "zero torque sent" in m["law_fault"]
    for k in range(20):
        want = np.zeros(3) if k in faulty_law.FAULTS else GOOD
        np.testing.assert_array_equal(trace.torque[k], want, err_msg=f"step {k}")


@pytest.mark.usefixtures("faulty")
def test_each_fault_says_why_and_bad_inputs_are_not_the_laws():
    from rrr3_model.model import Rrr3Model

    model = Rrr3Model()
    ctl = make_controller("faulty", model, load_controller_config())
    pose = np.asarray(model.params.home_pose, dtype=float)
    z = np.zeros(3)
    ref = Setpoint(pose, z, z)
    sample = ActuatorSample(model.inverse_kinematics(pose), z, z, z)
    outs = [ctl.update(k * 1e-3, sample, ref) for k in range(10)]
    assert [k for k, o in enumerate(outs) if o.fault] == FAULTY
    assert "raised ZeroDivisionError" in outs[3].message
    assert "returned the torque [nan  0.  0.] (shape (3,)), not three finite" in outs[5].message
    assert "(shape (4,)), not three finite numbers" in outs[7].message
    assert "returned a NoneType without a torque" in outs[9].message
    assert ctl.law_faults == ctl.faults == 4 and ctl.rejected_inputs == 0
    assert all(o.mode == "faulty" and np.all(np.isfinite(o.torque)) for o in outs)
    # a NaN sensor sample is rejected before the law sees it: an input, not a law fault
    law_calls = ctl.law.k
    bad = ActuatorSample(np.array([np.nan, 0.0, 0.0]), z, z, z)
    out = ctl.update(10e-3, bad, ref)
    assert out.fault and ctl.rejected_inputs == 1 and ctl.law_faults == 4
    assert ctl.law.k == law_calls
    np.testing.assert_array_equal(out.torque, GOOD)
    # reset() resets the law and the counters
    ctl.reset()
    assert ctl.law.resets == 2 and ctl.law_faults == 0 and ctl.law.k == 0


@pytest.mark.usefixtures("faulty")
def test_a_torque_beyond_the_limit_is_clipped_not_a_fault(monkeypatch):
    from rrr3_model.model import Rrr3Model

    monkeypatch.setattr(faulty_law, "GOOD_TORQUE", np.array([1e6, -1e6, 0.0]))
    cfg = load_controller_config()
    ctl = make_controller("faulty", Rrr3Model(), cfg)
    z = np.zeros(3)
    pose = np.asarray(Rrr3Model().params.home_pose, dtype=float)
    out = ctl.update(0.0, ActuatorSample(z, z, z, z), Setpoint(pose, z, z))
    lim = np.asarray(cfg.torque_limit)
    assert out.saturated and not out.fault
    np.testing.assert_array_equal(out.torque, [lim[0], -lim[1], 0.0])


def test_an_entry_point_naming_no_law_is_refused_by_name(register_plugin):
    register_plugin("not_a_law", "faulty_law:NOT_A_LAW")
    assert "not_a_law" in mode_names()
    with pytest.raises(PluginError, match=r"'not_a_law = faulty_law:NOT_A_LAW'.*names type"):
        check_mode("not_a_law")
    assert check_mode("example_ctc").schema() is not None  # the others still load
