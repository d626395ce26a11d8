"""example_ctc through the ROS graph in one process: the controller node selects it by its mode
parameter and declares its own parameters from its schema, the one-process cell runs it equal to
the ROS-free loop, and a misbehaving plug-in is counted by the node. In-process (a private rclpy
context each), lockstep, short runs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from rrr3_bringup.cell import run_cell
from rrr3_control.controllers import PluginController
from rrr3_control.errors import PluginError
from rrr3_study.closed_loop import run_closed_loop
from rrr3_study.scenario import resolve

SCENARIO = {"mode": "example_ctc", "disturbance": "harmonic", "duration": 0.3,
            "controller_overrides": {"example_ctc.kp": [300.0, 300.0, 300.0],
                                     "example_ctc.kd": [30, 30, 30]}}


@pytest.fixture
def context() -> Iterator[Any]:
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _controller(ctx: Any, **params: Any) -> Any:
    from rclpy.parameter import Parameter

    from rrr3_control.controller_node import ControllerNode

    return ControllerNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                           for k, v in params.items()])


def test_the_node_selects_it_and_declares_its_parameters(context):
    from rclpy.parameter import Parameter

    node = _controller(context, mode="example_ctc", **{"example_ctc.kp": [1.0, 2.0, 3.0]})
    try:
        assert isinstance(node.controller, PluginController)
        assert node.controller.mode == "example_ctc"
        np.testing.assert_array_equal(node.controller.law.kp, [1.0, 2.0, 3.0])
        assert list(node.get_parameter("example_ctc.kd").value) == [40.0, 40.0, 40.0]
        desc = node.describe_parameter("example_ctc.kp")
        assert "joint-space proportional gain" in desc.description
        # bounds from the schema on set; a plug-in is chosen at start: no run-time switch
        assert not node.set_parameters([Parameter("example_ctc.kp", value=[-1.0, 0.0, 0.0])]
                                       )[0].successful
        res = node.set_parameters([Parameter("mode", value="rac")])[0]
        assert not res.successful and "is a plug-in, chosen at start" in res.reason
        assert node.controller.mode == "example_ctc"
    finally:
        node.destroy_node()


def test_a_builtin_node_has_no_plugin_parameters_and_refuses_a_switch_to_one(context):
    from rclpy.parameter import Parameter

    from rrr3_common.errors import ParameterSpecError

    node = _controller(context, mode="rac")
    try:
        assert not node.has_parameter("example_ctc.kp")
        res = node.set_parameters([Parameter("mode", value="example_ctc")])[0]
        assert not res.successful and "'example_ctc' is a plug-in" in res.reason
        assert node.set_parameters([Parameter("mode", value="flrac")])[0].successful
    finally:
        node.destroy_node()
    with pytest.raises(ParameterSpecError, match="unknown parameter"):  # not declared for rac
        _controller(context, mode="rac", **{"example_ctc.kp": [1.0, 2.0, 3.0]})


def test_a_plugin_that_does_not_load_refuses_the_start(context, register_plugin):
    register_plugin("broken", "rrr3_no_such_module_xyz:LAW")
    with pytest.raises(PluginError, match="'broken = rrr3_no_such_module_xyz:LAW'"):
        _controller(context, mode="broken")


def test_the_one_process_cell_runs_it_equal_to_the_ros_free_loop():
    rs = resolve(SCENARIO)
    ref, ref_m = run_closed_loop(rs)
    res = run_cell(rs)
    assert ref_m["engine"] == "reference" and res.steps == len(ref.t) == 300
    diff = max(float(np.max(np.abs(getattr(res.trace, k) - getattr(ref, k))))
               for k in ("actual_pose", "torque", "estimated_pose"))
    assert diff <= 1e-9, diff
    assert res.metrics["rms_pos_err_m"] == pytest.approx(ref_m["rms_pos_err_m"], abs=1e-12)
    assert res.metrics["law_faults"] == ref_m["law_faults"] == 0
    assert res.controller["law_faults"] == 0 and res.controller["mode"] == "example_ctc"
    assert set(res.controller_history["mode"]) == {"example_ctc"}


def test_the_cell_counts_a_faulty_plugins_faults(register_plugin):
    import faulty_law

    register_plugin("faulty", "faulty_law:LAW")
    res = run_cell({"mode": "faulty", "disturbance": "none", "duration": 0.02})
    assert res.controller["law_faults"] == res.metrics["law_faults"] == len(faulty_law.FAULTS)
    assert "raised ZeroDivisionError" in res.metrics["law_fault"]
    np.testing.assert_array_equal(res.trace.torque, np.tile(faulty_law.GOOD_TORQUE, (20, 1)))
