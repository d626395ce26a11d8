"""The cell as three processes (full ROS 2 install: `ros2 launch rrr3_bringup cell.launch.py`).

The same nodes as the one-process `cell` (rrr3_bringup.cell), each in its own process:
simulator, trajectory and controller (and the recorder with `bag:=<dir>`), with the parameters
the cell and `cell_processes` give them (`rrr3_bringup.graph_parameters.launch_parameter_values`,
ROS-free: the scenario's start state, initial pose AND velocity on the path, its
disturbance, duration and mode, dt = the control period), so the graphs run the same. The
launch ends when the simulator exits (its `duration` reached, or a stop with an error).
Arguments ('' = the scenario's): scenario (name or YAML path), mode (a mode of the controller
registry, rrr3_control.registry: built-in or plug-in), disturbance (a name of
rrr3_sim config/disturbances.yaml: none | harmonic), duration [s], timing (lockstep | realtime),
bag (a bag directory: the recorder records the run there and the simulator waits for it, its
required_subscribers; '' = no recorder), overwrite (an existing bag), summary_path (the
simulator's final counters as JSON), control_rate_hz (the control rate of a sampled-data run:
the simulator's, the controller's control period and the trajectory's grid follow it),
marker_rate (the simulator's mechanism markers; off in real time unless given: each costs about
a 1 kHz period of the simulator's thread, docs/processes.md).
`ros2 run rrr3_bringup cell_processes` starts the same processes with the same values where
`launch` is not installed (docs/processes.md).

    ros2 launch rrr3_bringup cell.launch.py scenario:=demo mode:=flrac_afc disturbance:=harmonic

`launch` and `launch_ros` are not on PyPI: on this machine the file is only compiled by the tests
(the parameter values are tested through `launch_parameter_values`; tests/test_graph_launch.py).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from rrr3_control.registry import mode_names

ARGUMENTS = (
    ("scenario", "demo", "scenario name (rrr3_study config/scenarios) or YAML path"),
    ("mode", "", f"{' | '.join(mode_names())} ('' = the scenario's)"),
    ("disturbance", "", "none | harmonic ('' = the scenario's)"),
    ("duration", "", "run length [s of simulation] ('' = the scenario's)"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("bag", "", "record the run into this bag directory ('' = no recorder)"),
    ("overwrite", "false", "true: replace an existing bag at bag"),
    ("summary_path", "", "the simulator writes its final counters there as JSON ('' = none)"),
    ("control_rate_hz", "", "control rate [Hz], a whole divisor of the plant rate: a sample and "
     "a command every plant rate / control_rate_hz plant steps ('' = the plant rate)"),
    ("marker_rate", "", "the simulator's /robot_markers and /platform/pose [Hz of simulation "
     "time] ('' = the graph's own: 30 Hz in lockstep, off in real time; 0 = off)"),
)


def _graph(context):
    from rrr3_bringup.graph_parameters import GRAPH_NODES, RECORDER_NODE, launch_parameter_values

    args = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    values = launch_parameter_values(**args)
    order = list(GRAPH_NODES)
    if RECORDER_NODE.name in values:  # before the simulator, which waits for it anyway
        order.insert(len(order) - 1, RECORDER_NODE)
    nodes = {n.name: Node(package=n.package, executable=n.executable, name=n.name,
                          output="screen", parameters=[values[n.name]]) for n in order}
    on_exit = OnProcessExit(target_action=nodes["simulator"],
                            on_exit=[EmitEvent(event=Shutdown())])
    return [*nodes.values(), RegisterEventHandler(on_exit)]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments (ARGUMENTS) and the graph they configure."""
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=desc)
                              for name, default, desc in ARGUMENTS]
                             + [OpaqueFunction(function=_graph)])
