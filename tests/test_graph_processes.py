"""The three-process cell: simulator, trajectory and controller as separate executables, started the
way ``launch/cell.launch.py`` starts them on a full ROS 2 install (``launch`` is not on PyPI, so the
launch file itself cannot run here).

Each executable is resolved as ``ros2 run`` / launch_ros resolve it (tools/ros2run.py:
``<prefix>/lib/<pkg>/<exe>`` from the ament index) and gets what launch_ros's ``Node`` gives it:
``--ros-args -r __node:=<name> --params-file <file>``, the file written as launch_ros writes a
``parameters=[dict]`` (``{'/**': {'ros__parameters': dict}}``), the dict being the launch file's own
(``rrr3_bringup.graph_parameters.launch_parameter_values``), here with a short lockstep run.
Start-up is the nodes' business (the lockstep simulator starts when /actuators/state has a
subscriber and re-sends unanswered samples, the controller waits for its first setpoint, the
setpoint window is transient local), with one ordering: trajectory and controller start first, the
simulator once this test's /controller/status subscriber has matched the controller (an event, not a
sleep), so that the observer cannot miss the run. Fast DDS discovery between processes can take
~2.5 s here; a simulator that stepped before the trajectory's /clock subscription matched would lose
the ticks, the trajectory would never extend its 50 ms start window and the controller would hold a
stale setpoint (seen in 2 of 3 runs without the two parameters that follow): the launch parameters
therefore set the simulator's ``start_after_clock_subscriber`` and, since any /clock subscriber
(this test's probe, a recorder) meets that one while the trajectory's is not yet discovered,
``required_clock_subscribers`` ['trajectory'] (both checked below, as is setpoint_stale).

Checks: the simulator ends by itself with exit code 0 and logs ``done`` with the expected step
count and no rejected command; the controller's /controller/status, observed from this process (a
private context), reaches the last sample; controller and trajectory then exit 0 on SIGINT; no
process prints a traceback. Every wait is bounded; each child runs in a process group of its
own (tests/process_support.py), and only those groups are killed in the end.
"""
from __future__ import annotations

import re
import signal
import time

from process_support import Probe, Processes

from rrr3_bringup.isolation import isolate

DURATION = "0.3"     # [s of simulation]: a short lockstep run
OVERALL_S = 90.0     # start-up (numba cache loading, three processes on two cores) and the run
EXIT_S = 15.0        # after SIGINT / for the status to catch up
#: (package, executable, node name) in the launch file's order
NODES = (("rrr3_control", "trajectory", "trajectory"), ("rrr3_control", "controller", "controller"),
         ("rrr3_sim", "simulator", "simulator"))
#: A DDS domain of its own: never the one conftest gave this session's other tests.
DOMAIN_ID = isolate(environ={}).domain_id  # locked for this session (rrr3_bringup.isolation)
DONE = re.compile(r"done: (\d+) steps, t = [0-9.]+ s; rejected commands (\d+)")


def test_the_three_processes_run_a_lockstep_scenario_like_the_launch_file(tmp_path):
    from rrr3_bringup.cell import launch_parameter_values
    from rrr3_msgs.msg import ControllerStatus

    # as cell.launch.py calls it
    values = launch_parameter_values(duration=DURATION, timing="lockstep")
    sim_values = values["simulator"]
    assert sim_values["timing"] == "lockstep" and sim_values["duration"] == float(DURATION)
    assert sim_values["start_after_clock_subscriber"] is True   # the cross-process start-up guards
    assert sim_values["required_clock_subscribers"] == ["trajectory"]
    expected_steps = int(round(sim_values["duration"] / sim_values["dt"]))
    mode = values["controller"]["mode"]

    with Probe("graph_processes_probe", DOMAIN_ID) as probe, Processes(
            {"ROS_DOMAIN_ID": str(DOMAIN_ID)}, EXIT_S) as procs:
        statuses = probe.received.setdefault("/controller/status", [])
        status_sub = probe.subscribe(ControllerStatus, "/controller/status")
        spin, report, deadline = probe.spin, (lambda: procs.report(25)), procs.t0 + OVERALL_S
        for pkg, exe_name, name in NODES:
            if name == "simulator":  # the probe must see the run: matched before it can start
                procs.wait_until(lambda: status_sub.get_publisher_count() > 0,
                                 deadline - time.monotonic(), spin)
                assert status_sub.get_publisher_count() > 0, \
                    f"/controller/status never matched:\n{report()}"
            procs.node(tmp_path, pkg, exe_name, name, values[name])
        sim = procs.procs["simulator"]

        # the simulator ends the run by itself (as the launch does: OnProcessExit of the simulator)
        procs.wait_exit("simulator", deadline - time.monotonic(), spin)
        assert sim.poll() is not None, \
            f"the simulator did not finish within {OVERALL_S} s:\n{report()}"
        sim.wait(timeout=EXIT_S)
        for name in ("trajectory", "controller"):
            assert procs.running(name), f"{name} ended before the simulator did:\n{report()}"
        procs.wait_output_end(deadline - time.monotonic(), spin, ["simulator"])  # its last lines
        assert sim.returncode == 0, f"simulator exit code {sim.returncode}:\n{report()}"
        done = [m for m in map(DONE.search, procs.logs["simulator"]) if m]
        assert done, f"no 'done' line from the simulator:\n{report()}"
        assert int(done[-1].group(1)) == expected_steps, report()
        assert int(done[-1].group(2)) == 0, f"the simulator rejected commands:\n{report()}"

        # the controller answered every sample 0 .. expected_steps - 1; its status shows the last
        procs.wait_until(lambda: any(s.step == expected_steps - 1 for s in statuses),
                         min(deadline - time.monotonic(), EXIT_S), spin)
        steps = sorted({s.step for s in statuses})
        assert steps and steps[-1] == expected_steps - 1, (
            f"/controller/status: {len(statuses)} messages, last steps {steps[-5:]}, expected "
            f"{expected_steps - 1}:\n{report()}")
        stale = sorted({s.step for s in statuses if s.setpoint_stale})
        assert not stale, (f"the controller held a stale setpoint at steps "
                           f"{stale[:3]}..{stale[-1:]} ({len(stale)} of {len(steps)} observed):"
                           f"\n{report()}")
        last = next(s for s in statuses if s.step == expected_steps - 1)
        assert last.mode == mode and not last.setpoint_stale and last.rejected_inputs == 0, last

        for name in ("controller", "trajectory"):
            procs.signal(name, signal.SIGINT)
        for name in ("controller", "trajectory"):
            procs.wait_exit(name, EXIT_S, spin)
            assert not procs.running(name), \
                f"{name} still running {EXIT_S} s after SIGINT:\n{report()}"
            assert procs.procs[name].returncode == 0, \
                f"{name} exit code {procs.procs[name].returncode} on SIGINT:\n{report()}"
        procs.wait_output_end(deadline - time.monotonic(), spin)
        for name, log in procs.logs.items():
            assert not [ln for ln in log if "Traceback (most recent call last)" in ln], \
                f"{name} printed a traceback:\n{report()}"
