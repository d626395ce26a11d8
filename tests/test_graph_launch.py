"""The launch file of the three-process cell: always compiled; imported and its description built
where `launch`/`launch_ros` import (a full ROS 2 install), skipped with the reason otherwise; the
parameters it gives the nodes (rrr3_bringup.graph_parameters.launch_parameter_values, the ROS-free
module the cell and cell_processes use too) are checked everywhere."""

from __future__ import annotations

import importlib.util
import os
import py_compile
from pathlib import Path
from typing import Any

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH = os.path.join(REPO, "src", "rrr3_bringup", "launch", "cell.launch.py")


def test_the_launch_file_compiles():
    py_compile.compile(LAUNCH, doraise=True)


def test_the_launch_description_names_the_three_nodes():
    pytest.importorskip("launch", reason="launch is not on PyPI (no full ROS 2 install here)")
    pytest.importorskip("launch_ros",
                        reason="launch_ros is not on PyPI (no full ROS 2 install here)")
    spec = importlib.util.spec_from_file_location("cell_launch", LAUNCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    ctx = LaunchContext()
    for e in ld.entities:
        if isinstance(e, DeclareLaunchArgument):
            e.visit(ctx)  # the argument defaults
    made = [x for e in ld.entities if isinstance(e, OpaqueFunction) for x in (e.execute(ctx) or [])]
    nodes = [e for e in made if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ["controller", "simulator", "trajectory"]


def test_the_launch_file_reads_the_ros_free_parameters_only():
    """The launch file imports rrr3_bringup.graph_parameters (no rclpy, no node class) and the
    controller registry (rrr3_control.registry, for the mode list), not the cell, and declares
    a launch argument for every launch_parameter_values argument (bag: the recorder)."""
    import ast
    import inspect

    from rrr3_bringup.graph_parameters import launch_parameter_values

    tree = ast.parse(Path(LAUNCH).read_text(encoding="utf-8"))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "rrr3_bringup.graph_parameters" in imported
    others = sorted(m for m in imported if m and m.startswith("rrr3_"))
    assert others == ["rrr3_bringup.graph_parameters", "rrr3_control.registry"], others
    arguments: Any = next(n for n in tree.body if isinstance(n, ast.Assign)
                          and getattr(n.targets[0], "id", "") == "ARGUMENTS")
    names = [e.elts[0].value for e in arguments.value.elts]
    assert names == list(inspect.signature(launch_parameter_values).parameters)
    assert "bag" in names


def test_the_launch_files_mode_help_lists_every_registered_mode():
    """The mode argument's help is made from the controller registry: every mode of
    rrr3_control.registry.mode_names (built-in and plug-in), in the registry's order, and nothing
    else."""
    import ast

    from rrr3_control.registry import mode_names

    tree = ast.parse(Path(LAUNCH).read_text(encoding="utf-8"))
    arguments: Any = next(n for n in tree.body if isinstance(n, ast.Assign)
                          and getattr(n.targets[0], "id", "") == "ARGUMENTS")
    mode = next(e for e in arguments.value.elts if e.elts[0].value == "mode")
    help_code = compile(ast.Expression(mode.elts[2]), LAUNCH, "eval")
    help_text = eval(help_code, {"mode_names": mode_names})
    listed = help_text.split(" (")[0].split(" | ")
    assert listed == list(mode_names()) and "rac" in listed, help_text
    # made from the registry, not a list written out: another registry gives another help
    other = eval(help_code, {"mode_names": lambda: ("mode_a", "mode_b")})
    assert other.split(" (")[0].split(" | ") == ["mode_a", "mode_b"], other


def test_the_launch_parameters_with_a_bag_start_the_recorder(tmp_path):
    from rrr3_bringup.graph_parameters import launch_parameter_values

    bag = str(tmp_path / "bag")
    values = launch_parameter_values(duration="0.3", bag=bag)
    assert values["recorder"] == {"output_dir": bag, "overwrite": False, "exit_on_done": False,
                                  "batches": True}
    assert values["simulator"]["required_subscribers"] == ["recorder"]  # it waits for it
    # the recorder takes the simulator's and the controller's batches (docs/recording.md)
    assert values["simulator"]["record_batch_steps"] == 10
    assert values["controller"]["status_batch_samples"] == 10
    assert "recorder" not in launch_parameter_values(duration="0.3")


def test_the_launch_parameters_are_the_cells_with_the_start_velocity_on_the_path():
    """The three-process graph gets the one-process cell's parameters (launch_parameter_values ->
    graph_parameter_values): the simulator starts at the path's start pose AND velocity."""
    from rrr3_bringup.graph_parameters import graph_parameter_values, launch_parameter_values
    from rrr3_study.scenario import make_scenario, resolve_scenario, start_state

    values = launch_parameter_values()  # the launch file's defaults
    # the one documented difference: across processes the simulator also waits for /clock's
    # subscriber, and for the trajectory's by name, up to 30 s (docs/processes.md)
    across = {"start_after_clock_subscriber": True, "required_clock_subscribers": ["trajectory"],
              "start_wait_timeout": 30.0}
    # and a supervisor (the launch file, cell_processes) ends the trajectory and the controller
    supervised = {"exit_on_done": False}
    assert values == graph_parameter_values(resolve_scenario("demo"), simulator=across,
                                            controller=supervised, trajectory=supervised)
    one_process = graph_parameter_values(resolve_scenario("demo"))["simulator"]
    assert "start_after_clock_subscriber" not in one_process
    assert "required_clock_subscribers" not in one_process
    pose, vel = start_state(resolve_scenario("demo"))
    sim = values["simulator"]
    assert sim["initial_pose"] == list(pose) and sim["initial_velocity"] == list(vel)
    assert max(abs(v) for v in vel) > 1e-3  # on the path, not at rest
    moved = launch_parameter_values(mode="rac", disturbance="none", duration="0.5",
                                    timing="realtime")
    assert moved == graph_parameter_values(make_scenario(**{
        **{f: getattr(resolve_scenario("demo"), f) for f in ("initial_state", "initial_offset",
                                                             "name",
                                                             "controller_overrides",
                                                             "controller_model_overrides",
                                                             "trajectory_overrides",
                                                             "plant_overrides")},
        "mode": "rac", "disturbance": "none", "duration": 0.5}), "realtime",
        # real time across processes: setpoints in windows, /clock at 50 Hz (no recorder)
        simulator={**across, "clock_decimation": 20, "marker_rate": 0.0},
        controller={"newest_sample_only": True, "own_loop": True, "setpoint_stream": False,
                    **supervised},
        trajectory={"own_loop": True, "stream": False, "window_rate_hz": 10.0,
                    "window_length": 0.3, **supervised})
    assert moved["controller"]["mode"] == "rac" and moved["simulator"]["duration"] == 0.5
    assert (moved["simulator"]["disturbance.model"] == "none"
            and moved["simulator"]["timing"] == "realtime")
