"""The graph's parameter values (rrr3_bringup.graph_parameters): one ROS-free source
for the one-process cell, cell_processes and the launch file.

Checked here: the module imports no rclpy (a fresh interpreter), its disturbance encoding is
the simulator node's own (one implementation, rrr3_sim.disturbance.disturbance_parameters), and the
one-process cell's Parameter overrides are exactly these values.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rrr3_bringup.graph_parameters import (
    CROSS_PROCESS_SIMULATOR,
    GRAPH_NODES,
    RECORDED_CROSS_PROCESS,
    SUPERVISED,
    disturbance_parameters,
    graph_parameter_values,
    process_parameter_values,
    scenario_with,
)
from rrr3_study.scenario import resolve_scenario


def test_the_module_imports_no_rclpy():
    code = ("import json, sys, rrr3_bringup.graph_parameters\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


@pytest.mark.parametrize("cfg", [{"model": "none"}, {"model": "harmonic"},
                                 {"model": "harmonic", "amplitude": 5, "joint": 2},
                                 {"model": "step", "joint": 1, "amplitude": 3.0, "t0": 0.1}, {}])
def test_the_disturbance_encoding_is_the_simulators(cfg):
    from rrr3_sim.disturbance import flat_disturbance_config
    from rrr3_sim.simulator_node import disturbance_parameters as sim_encoding

    assert sim_encoding is disturbance_parameters  # one implementation (rrr3_sim.disturbance)
    flat = disturbance_parameters(cfg)
    # the simulator reads back what it was given (the inverse of the encoding)
    back = flat_disturbance_config(flat)
    assert disturbance_parameters(back) == flat


def test_the_cell_overrides_are_these_values():
    from rrr3_bringup.cell_run import graph_parameters

    sc = resolve_scenario("demo")
    values = graph_parameter_values(sc, "realtime", controller={"status_decimation": 10})
    params = graph_parameters(sc, "realtime", controller={"status_decimation": 10})
    assert set(params) == set(values) == {n.name for n in GRAPH_NODES}
    for name, plist in params.items():
        assert {p.name: p.value for p in plist} == values[name]


def test_the_processes_add_only_the_start_up_guard_and_the_recorder(tmp_path):
    sc = scenario_with(resolve_scenario("demo"), "rac", "none", 0.5)
    assert (sc.mode, sc.disturbance, sc.duration) == ("rac", {"model": "none"}, 0.5)
    plain = graph_parameter_values(sc, "lockstep")
    procs = process_parameter_values(sc, "lockstep")
    # a supervisor (cell_processes, the launch file) ends the trajectory and the controller
    assert procs == graph_parameter_values(sc, "lockstep", simulator=CROSS_PROCESS_SIMULATOR,
                                           controller=SUPERVISED, trajectory=SUPERVISED)
    assert {k: v for k, v in procs["simulator"].items() if k not in CROSS_PROCESS_SIMULATOR} \
        == plain["simulator"]
    bag = str(tmp_path / "bag")
    rec = process_parameter_values(sc, "lockstep", bag=bag)
    assert rec["recorder"] == {"output_dir": bag, "overwrite": False, "exit_on_done": False,
                               "batches": True}
    assert {k: rec[k] for k in plain} != {}
    # recorded: the simulator's and the controller's per-step messages reach it in batches
    assert rec["controller"] == {**plain["controller"], "exit_on_done": False,
                                 **RECORDED_CROSS_PROCESS["controller"]}
    assert rec["simulator"] == {**procs["simulator"], "required_subscribers": ["recorder"],
                                **RECORDED_CROSS_PROCESS["simulator"]}


def test_realtime_processes_take_setpoints_in_windows_and_nothing_for_viewers_goes_per_step(
        tmp_path):
    """In real time across processes the trajectory publishes windows (not the stream, also when
    a recorder records it: the recorder writes the windows' setpoints as /setpoint), the
    controller takes only them, the recorder takes its per-step messages in batches, /clock
    comes at REALTIME_CLOCK_RATE_HZ without a recorder and per step with one; the viewer topics'
    rates (the packaged defaults, which no runner overrides) are below one message a step."""
    from rrr3_bringup.graph_parameters import REALTIME_CLOCK_RATE_HZ
    from rrr3_common.params import load_node_settings
    from rrr3_common.stamps import decimation
    from rrr3_study.scenario import resolve

    sc = resolve("demo")
    dt = sc.controller_config.control_period
    live = process_parameter_values(sc, "realtime")
    assert live["simulator"]["clock_decimation"] == round(1.0 / (REALTIME_CLOCK_RATE_HZ * dt)) > 1
    assert live["trajectory"]["stream"] is False and live["trajectory"]["window_rate_hz"] > 0
    assert live["trajectory"]["window_length"] > 1.0 / live["trajectory"]["window_rate_hz"]
    assert live["controller"]["setpoint_stream"] is False
    rec = process_parameter_values(sc, "realtime", bag=str(tmp_path / "bag"))
    assert "clock_decimation" not in rec["simulator"]  # the recorder records /clock per step
    assert rec["trajectory"] == live["trajectory"]  # windows only: nothing per step
    assert rec["trajectory"]["stream"] is False and rec["controller"]["setpoint_stream"] is False
    assert rec["recorder"]["batches"] is True  # it expands the windows into /setpoint
    for values in (live, rec):
        for name, rates in (("trajectory", ("marker_rate", "path_marker_rate")),
                            ("controller", ("diagnostics_rate",))):
            own = {**load_node_settings("rrr3_control", f"{name}_node").defaults,
                   **values[name]}
            assert all(decimation(own[r], dt) > 1 for r in rates), (name, rates)
    lock = process_parameter_values(sc, "lockstep")  # lockstep: the stream, /clock per step
    assert not {"stream", "window_rate_hz", "clock_decimation", "setpoint_stream"} & {
        k for v in lock.values() for k in v}


def test_realtime_processes_leave_the_mechanism_markers_out_unless_asked(tmp_path):
    """In real time across processes the simulator's marker_rate is 0 (a MarkerArray costs about
    a 1 kHz period of its thread), with or without a recorder; lockstep keeps the simulator's
    own; a runner's marker_rate (>= 0) wins over both, -1 leaves the graph's choice."""
    from rrr3_bringup.graph_parameters import REALTIME_CROSS_PROCESS_SIMULATOR, marker_parameters
    from rrr3_study.scenario import resolve

    sc = resolve("demo")
    assert REALTIME_CROSS_PROCESS_SIMULATOR == {"marker_rate": 0.0}
    for bag in ("", str(tmp_path / "bag")):
        assert process_parameter_values(sc, "realtime", bag=bag)["simulator"]["marker_rate"] == 0
        assert "marker_rate" not in process_parameter_values(sc, "lockstep", bag=bag)["simulator"]
    assert marker_parameters({"marker_rate": -1.0}) == {} == marker_parameters({})
    back = marker_parameters({"marker_rate": 30.0})
    assert back == {"marker_rate": 30.0}
    assert process_parameter_values(sc, "realtime", simulator=back)["simulator"][
        "marker_rate"] == 30.0
    assert process_parameter_values(sc, "lockstep", simulator=marker_parameters(
        {"marker_rate": 0.0}))["simulator"]["marker_rate"] == 0.0


def test_the_launch_files_marker_rate_reaches_the_simulator():
    """launch_parameter_values' marker_rate: '' keeps the graph's own (off in real time), a number
    sets the simulator's, anything else is a ScenarioError naming it."""
    from rrr3_bringup.graph_parameters import launch_parameter_values
    from rrr3_study.scenario import ScenarioError

    assert launch_parameter_values(timing="realtime")["simulator"]["marker_rate"] == 0.0
    assert "marker_rate" not in launch_parameter_values()["simulator"]
    assert launch_parameter_values(timing="realtime", marker_rate="30")["simulator"][
        "marker_rate"] == 30.0
    with pytest.raises(ScenarioError, match="marker_rate must be a number of Hz, got 'fast'"):
        launch_parameter_values(marker_rate="fast")
