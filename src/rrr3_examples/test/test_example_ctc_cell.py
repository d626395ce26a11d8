"""example_ctc through the ROS graph in one process: the controller node selects it by its mode
parameter and declares its own parameters from its schema, the one-process cell runs it equal to
the ROS-free loop, and a misbehaving plug-in is counted by the node; a controller node of one's
own (defined here) drives the same cell. The cell runs come from the rrr3_testing pytest plugin
(fixture ``rrr3_cell``), as a user's package would test its controller. In-process (a private
rclpy context each), lockstep, short runs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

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


def test_the_one_process_cell_runs_it_equal_to_the_ros_free_loop(rrr3_cell):
    rs = resolve(SCENARIO)
    ref, ref_m = run_closed_loop(rs)
    res = rrr3_cell(rs)
    assert ref_m["engine"] == "reference" and res.summary["steps"] == len(ref.t) == 300
    diff = max(float(np.max(np.abs(getattr(res.trace, k) - getattr(ref, k))))
               for k in ("actual_pose", "torque", "estimated_pose"))
    assert diff <= 1e-9, diff
    assert res.metrics["rms_pos_err_m"] == pytest.approx(ref_m["rms_pos_err_m"], abs=1e-12)
    assert res.metrics["law_faults"] == ref_m["law_faults"] == 0
    ctl = res.summary["controller"]
    assert ctl["law_faults"] == 0 and ctl["mode"] == res.summary["mode"] == "example_ctc"
    assert set(res.cell.controller_history["mode"]) == {"example_ctc"}


def test_the_cell_counts_a_faulty_plugins_faults(register_plugin, rrr3_cell):
    import faulty_law

    register_plugin("faulty", "faulty_law:LAW")
    res = rrr3_cell(mode="faulty", disturbance="none", duration=0.02)
    law_faults = res.summary["controller"]["law_faults"]
    assert law_faults == res.metrics["law_faults"] == len(faulty_law.FAULTS)
    assert "raised ZeroDivisionError" in res.metrics["law_fault"]
    np.testing.assert_array_equal(res.trace.torque, np.tile(faulty_law.GOOD_TORQUE, (20, 1)))


def _holding_pd(kp: float, kd: float) -> type:
    """A controller node of one's own, as a user writes it (rclpy and rrr3_msgs only): a joint PD
    (``kp`` [N m/rad], ``kd`` [N m s/rad]) holding the joint angles of the first sample. It answers
    every sample on actuators/command, echoing the sample's stamp, step and session, and keeps
    the torque it sent per step."""
    from rclpy.node import Node

    from rrr3_msgs.msg import ActuatorState, TorqueCommand

    class HoldingPD(Node):
        def __init__(self, **kwargs: Any):
            super().__init__("holding_pd", **kwargs)
            self.hold: np.ndarray | None = None
            self.sent: dict[int, np.ndarray] = {}
            self.pub = self.create_publisher(TorqueCommand, "actuators/command", 10)
            self.create_subscription(ActuatorState, "actuators/state", self.on_sample, 10)

        def on_sample(self, msg: Any) -> None:
            q, q_dot = np.array(msg.position), np.array(msg.velocity)
            if self.hold is None:
                self.hold = q
            tau = kp * (self.hold - q) - kd * q_dot
            self.pub.publish(TorqueCommand(header=msg.header, step=msg.step,
                                           session=msg.session, effort=tau.tolist()))
            self.sent[msg.step] = tau

    return HoldingPD


def test_a_controller_node_of_ones_own_drives_the_cell(rrr3_cell):
    """The node is passed in (made in the cell's context): every step applies the torque it sent
    for that step, none is refused or missed, and its PD holds the platform (started at rest)
    against the harmonic disturbance closer to its start than zero torque (the same node with zero
    gains) does."""
    nodes: list[Any] = []

    def run(kp: float, kd: float) -> Any:
        holding_pd = _holding_pd(kp, kd)

        def make(context: Any) -> Any:  # the cell calls it with its private context
            nodes.append(holding_pd(context=context))
            return nodes[-1]

        return rrr3_cell(controller_node=make, disturbance="harmonic", duration=0.2,
                         initial_state="rest")

    held, free = run(100.0, 4.0), run(0.0, 0.0)
    steps = held.summary["steps"]
    assert steps == free.summary["steps"] == 200 and held.summary["mode"] == "node:/holding_pd"
    sent = np.array([nodes[0].sent[k] for k in range(steps)])
    assert np.abs(sent).max() > 1.0  # it did push
    np.testing.assert_array_equal(free.trace.applied_torque, np.zeros((steps, 3)))
    np.testing.assert_array_equal(held.trace.applied_torque, sent)
    np.testing.assert_array_equal(held.trace.torque, sent)  # the cell knows the applied side only
    assert np.isnan(held.trace.estimated_pose).all()
    for res in (held, free):
        sim = res.summary["simulator"]
        assert sim["rejected_commands"] == sim["missed_commands"] == 0, res.describe()
        assert not res.metrics["diverged"], res.describe()

    def drift(res: Any) -> np.ndarray:  # largest |x - x0|, |y - y0|, |phi - phi0|
        return np.max(np.abs(res.trace.actual_pose - res.trace.actual_pose[0]), axis=0)

    # measured: held 0.45, 0.45, 0.29 of free (x, y, phi)
    assert np.all(drift(held) < 0.6 * drift(free)), (drift(held), drift(free))
