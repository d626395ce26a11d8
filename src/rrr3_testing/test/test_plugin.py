"""The rrr3_testing pytest plugin as a user's package meets it: registered through ``pytest11``
and loaded by pytest without being asked, its fixtures listed; ``rrr3_cell`` runs a built-in mode
in lockstep equal to the ROS-free closed loop, on a DDS domain the process holds a lock on; a
controller node that never answers ends the run with a CellError at the simulator's command
timeout; arguments that cannot run are refused before the run starts; a failed test's report
lists its runs."""

from __future__ import annotations

import fcntl
import os
from importlib import metadata
from typing import Any

import numpy as np
import pytest

import rrr3_testing.plugin

LOCK = "/tmp/rrr3_dds_domain_{}.lock"


def test_the_plugin_is_an_entry_point_pytest_loads(request):
    eps = [e for e in metadata.entry_points(group="pytest11") if e.name == "rrr3_testing"]
    assert [e.value for e in eps] == ["rrr3_testing.plugin"]
    assert request.config.pluginmanager.get_plugin("rrr3_testing") is rrr3_testing.plugin


def test_a_builtin_mode_runs_in_lockstep_equal_to_the_ros_free_loop(rrr3_cell, rrr3_domain):
    from rrr3_study.closed_loop import run_closed_loop

    res = rrr3_cell(mode="rac", disturbance="harmonic", duration=0.2)
    ref, ref_m = run_closed_loop({"mode": "rac", "disturbance": "harmonic", "duration": 0.2})
    assert res.summary["steps"] == len(ref.t) == 200 and res.summary["mode"] == "rac"
    for key in ("actual_pose", "torque", "applied_torque", "estimated_pose"):
        np.testing.assert_allclose(getattr(res.trace, key), getattr(ref, key), rtol=0,
                                   atol=1e-9, err_msg=key)
    assert res.metrics["rms_pos_err_m"] == pytest.approx(ref_m["rms_pos_err_m"], abs=1e-12)
    sim = res.summary["simulator"]
    assert sim["rejected_commands"] == sim["missed_commands"] == 0, res.describe()
    assert res.summary["controller"]["samples"] >= 200
    assert rrr3_cell.runs == [res]
    # the run's domain is the session's, one of the process's own: not ROS_DOMAIN_ID's, and its
    # lock is held (by this process: another open of the lock file cannot take it)
    assert res.summary["domain_id"] == rrr3_domain
    assert str(rrr3_domain) != os.environ.get("ROS_DOMAIN_ID", "")
    fd = os.open(LOCK.format(rrr3_domain), os.O_RDWR)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


def _silent_node(**kwargs: Any) -> Any:
    """A controller node that subscribes to the samples and never answers."""
    from rclpy.node import Node

    from rrr3_msgs.msg import ActuatorState

    node = Node("silent", **kwargs)
    node.create_subscription(ActuatorState, "actuators/state", lambda _msg: None, 10)
    return node


def test_a_node_that_never_answers_ends_the_run_with_an_error(rrr3_cell):
    from rrr3_testing import CellError

    # the simulator's command_timeout ends it (not the run's wall_timeout, 66 s here)
    with pytest.raises(CellError, match=r"the simulator stopped: lockstep: no command for step 0 "
                                        r".* within command_timeout = 0.5 s"):
        rrr3_cell(controller_node=_silent_node, duration=0.2,
                  simulator_parameters={"command_timeout": 0.5})
    assert rrr3_cell.runs == []


def test_what_cannot_run_is_refused(rrr3_cell, rrr3_domain):
    import rclpy
    from rclpy.node import Node

    from rrr3_testing import CellError

    with pytest.raises(CellError, match="give one of them"):
        rrr3_cell(mode="rac", controller_node=_silent_node)
    with pytest.raises(CellError, match="must return an rclpy Node, got int"):
        rrr3_cell(controller_node=lambda context: 3, duration=0.01)  # noqa: ARG005
    other = rclpy.Context()
    rclpy.init(context=other, domain_id=rrr3_domain)
    made_before = Node("made_before", context=other)
    try:
        with pytest.raises(CellError, match="not a node: the node must be made in the run's"):
            rrr3_cell(controller_node=made_before, duration=0.01)
        with pytest.raises(CellError, match="made in the context it is given"):
            rrr3_cell(controller_node=lambda context: Node("elsewhere",  # noqa: ARG005
                                                           context=other), duration=0.01)
    finally:
        made_before.destroy_node()
        rclpy.try_shutdown(context=other)
    assert rrr3_cell.runs == []


def test_a_failed_test_reports_its_runs_and_the_fixtures_are_listed(pytester):
    pytester.makepyfile(test_user="""
        def test_fails(rrr3_cell):
            class Run:
                def describe(self):
                    return "rac: 10 steps, a line of the run"
            rrr3_cell.runs.append(Run())
            assert False
        """)
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*- rrr3_cell -*", "rac: 10 steps, a line of the run"])
    listed = pytester.runpytest_inprocess("--fixtures", "-p", "no:cacheprovider")
    listed.stdout.fnmatch_lines(["*fixtures defined from rrr3_testing.plugin*",
                                 "rrr3_domain [[]session scope[]] -- *",
                                 "*The DDS domain id of the session's in-process cells*",
                                 "rrr3_cell -- *", "*A factory of in-process cell runs*"])
