"""The three-process cell: simulator, trajectory and controller as separate executables, started the
way ``launch/cell.launch.py`` starts them on a full ROS 2 install (``launch`` is not on PyPI, so the
launch file itself cannot run here).

Each executable is resolved as ``ros2 run`` / launch_ros resolve it (tools/ros2run.py:
``<prefix>/lib/<pkg>/<exe>`` from the ament index) and gets what launch_ros's ``Node`` gives it:
``--ros-args -r __node:=<name> --params-file <file>``, the file written as launch_ros writes a
``parameters=[dict]`` (``{'/**': {'ros__parameters': dict}}``), the dict being the launch file's
own (``rrr3_bringup.cell.launch_parameter_values``), here with a short lockstep run. Start-up is
the nodes' business (the lockstep simulator starts when /actuators/state has a subscriber and
re-sends unanswered samples, the controller waits for its first setpoint, the setpoint window is
transient local), with one ordering: trajectory and controller start first, the simulator once this
test's /controller/status subscriber has matched the controller (an event, not a sleep), so that
the observer cannot miss the run. Fast DDS discovery between processes can take ~2.5 s here; a
simulator that stepped before the trajectory's /clock subscription matched would lose the ticks, the
trajectory would never extend its 50 ms start window and the controller would hold a stale setpoint
(seen in 2 of 3 runs before the fix): the launch parameters therefore set the simulator's
``start_after_clock_subscriber`` (checked below, and the check on setpoint_stale stays).

Checks: the simulator ends by itself with exit code 0 and logs ``done`` with the expected step
count and no rejected command; the controller's /controller/status, observed from this process (a
private context), reaches the last sample; controller and trajectory then exit 0 on SIGINT; no
process prints a traceback. Every wait is bounded; all children are killed in the end.
"""
from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import threading
import time

import yaml
from ros2run import find_executable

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


def _reader(name: str, stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put((name, line.rstrip("\n")))
    lines.put((name, None))


def _params_file(tmp_path, name: str, values: dict) -> str:
    """The parameter file launch_ros writes for ``Node(parameters=[values])``."""
    path = tmp_path / f"launch_params_{name}.yaml"
    path.write_text(yaml.dump({"/**": {"ros__parameters": values}}, default_flow_style=False))
    return str(path)


def test_the_three_processes_run_a_lockstep_scenario_like_the_launch_file(tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rrr3_bringup.cell import launch_parameter_values
    from rrr3_common.qos import GRAPH_QOS
    from rrr3_msgs.msg import ControllerStatus

    values = launch_parameter_values(duration=DURATION, timing="lockstep")  # as cell.launch.py calls it
    sim_values = values["simulator"]
    assert sim_values["timing"] == "lockstep" and sim_values["duration"] == float(DURATION)
    assert sim_values["start_after_clock_subscriber"] is True   # the cross-process start-up guard
    expected_steps = int(round(sim_values["duration"] / sim_values["dt"]))
    mode = values["controller"]["mode"]

    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID), "PYTHONUNBUFFERED": "1"}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = rclpy.create_node("graph_processes_probe", context=ctx, use_global_arguments=False)
    statuses: list = []
    status_sub = node.create_subscription(ControllerStatus, "/controller/status", statuses.append, GRAPH_QOS)
    exe = SingleThreadedExecutor(context=ctx)
    exe.add_node(node)

    lines: queue.Queue = queue.Queue()
    logs = {name: [] for _, _, name in NODES}
    procs: dict = {}
    eof: set = set()
    t0 = time.monotonic()
    deadline = t0 + OVERALL_S

    def pump(timeout: float) -> None:
        """Spin the probe once, then take every output line that is there."""
        exe.spin_once(timeout_sec=timeout)
        while True:
            try:
                name, line = lines.get_nowait()
            except queue.Empty:
                return
            if line is None:
                eof.add(name)
            else:
                logs[name].append(f"{time.monotonic() - t0:7.2f} {line}")

    def report() -> str:
        return "\n".join(f"--- {n} (exit {procs[n].poll() if n in procs else '-'}):\n" + "\n".join(logs[n][-25:])
                         for n in logs)

    try:
        for pkg, exe_name, name in NODES:
            cmd = [find_executable(pkg, exe_name), "--ros-args", "-r", f"__node:={name}",
                   "--params-file", _params_file(tmp_path, name, values[name])]
            if name == "simulator":  # the probe must see the run: matched before it can start
                while status_sub.get_publisher_count() == 0 and time.monotonic() < deadline:
                    pump(0.05)
                assert status_sub.get_publisher_count() > 0, f"/controller/status never matched:\n{report()}"
            procs[name] = p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                               text=True, env=env)
            threading.Thread(target=_reader, args=(name, p.stdout, lines), daemon=True).start()
        sim = procs["simulator"]

        # the simulator ends the run by itself (as the launch does: OnProcessExit of the simulator)
        while sim.poll() is None and time.monotonic() < deadline:
            pump(0.05)
        assert sim.poll() is not None, f"the simulator did not finish within {OVERALL_S} s:\n{report()}"
        sim.wait(timeout=EXIT_S)
        for name in ("trajectory", "controller"):
            assert procs[name].poll() is None, f"{name} ended before the simulator did:\n{report()}"
        while "simulator" not in eof and time.monotonic() < deadline:  # its last lines
            pump(0.05)
        assert sim.returncode == 0, f"simulator exit code {sim.returncode}:\n{report()}"
        done = [m for m in map(DONE.search, logs["simulator"]) if m]
        assert done, f"no 'done' line from the simulator:\n{report()}"
        assert int(done[-1].group(1)) == expected_steps, report()
        assert int(done[-1].group(2)) == 0, f"the simulator rejected commands:\n{report()}"

        # the controller answered every sample 0 .. expected_steps - 1; its status shows the last
        status_deadline = min(deadline, time.monotonic() + EXIT_S)
        while not any(s.step == expected_steps - 1 for s in statuses) and time.monotonic() < status_deadline:
            pump(0.05)
        steps = sorted({s.step for s in statuses})
        assert steps and steps[-1] == expected_steps - 1, (
            f"/controller/status: {len(statuses)} messages, last steps {steps[-5:]}, expected "
            f"{expected_steps - 1}:\n{report()}")
        stale = sorted({s.step for s in statuses if s.setpoint_stale})
        assert not stale, (f"the controller held a stale setpoint at steps {stale[:3]}..{stale[-1:]} "
                           f"({len(stale)} of {len(steps)} observed):\n{report()}")
        last = next(s for s in statuses if s.step == expected_steps - 1)
        assert last.mode == mode and not last.setpoint_stale and last.rejected_inputs == 0, last

        for name in ("controller", "trajectory"):
            procs[name].send_signal(signal.SIGINT)
        for name in ("controller", "trajectory"):
            end = time.monotonic() + EXIT_S
            while procs[name].poll() is None and time.monotonic() < end:
                pump(0.05)
            assert procs[name].poll() is not None, f"{name} still running {EXIT_S} s after SIGINT:\n{report()}"
            assert procs[name].returncode == 0, f"{name} exit code {procs[name].returncode} on SIGINT:\n{report()}"
        while eof != set(logs) and time.monotonic() < deadline:
            pump(0.05)
        for name, log in logs.items():
            assert not [ln for ln in log if "Traceback (most recent call last)" in ln], \
                f"{name} printed a traceback:\n{report()}"
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        for p in procs.values():
            try:
                p.wait(timeout=EXIT_S)
            except subprocess.TimeoutExpired:
                pass
        exe.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
