"""A writer waits for its readers' acknowledgements before it exits (rrr3_common.qos.
wait_for_acks_on_exit), tested on the trajectory executable, with real separate processes.

A process that exits at once takes its unsent or unrepaired samples with it: a separate recorder
starved of CPU then silently misses the last setpoints (docs/processes.md, "Start-up: the
trajectory by name, and the writers' last samples"). Here a reader process that has taken the
start window is stopped (SIGSTOP: it cannot acknowledge), this test's /clock moves the trajectory
on, this test's own /setpoint subscription sees the new setpoints published, and the trajectory,
given SIGINT, waits for the stopped reader: the reader let go on 0.5 s later still gets the last
setpoint, and one that stays stopped is named in a warning after the bound (EXIT_ACK_TIMEOUT_S,
4 s: the acknowledgements come with Fast DDS's heartbeat, every 3 s). Every wait is bounded;
the test stops only the processes it started (process groups, tests/process_support.py).
"""
from __future__ import annotations

import signal
import sys
import time

import pytest
from process_support import Probe, Processes

START_S = 60.0   # start-up (Python imports, discovery ~2.5 s on this machine)
EXIT_S = 15.0    # after SIGINT
ACK_WARNING = "exit: not every reader acknowledged the last samples within"

#: A reader process: subscribes to /setpoint (the trajectory's QoS), prints 'window' once it holds
#: the start window (the transient-local history), then only spins.
READER = r"""
import rclpy
from rrr3_msgs.msg import CartesianSetpoint
from rrr3_common.qos import setpoint_qos
rclpy.init()
node = rclpy.create_node("ack_reader")
got = []
def on_setpoint(msg):
    got.append(msg)
    if len(got) == 51:
        print("window", flush=True)
    t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    if abs(t - 0.15) < 1e-9:
        print("got t = 0.15", flush=True)
node.create_subscription(CartesianSetpoint, "setpoint", on_setpoint, setpoint_qos(100))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


@pytest.mark.parametrize("resume_after_s", [None, 0.5])
def test_the_trajectory_waits_for_its_readers_acknowledgements_before_it_exits(tmp_path,
                                                                              resume_after_s):
    """resume_after_s None: the reader stays stopped, the trajectory waits its 4 s and warns;
    0.5: the reader goes on 0.5 s after the trajectory's SIGINT and gets the last setpoint
    (t = 0.15 s, published while it was stopped) from the trajectory still waiting for it."""
    from rosgraph_msgs.msg import Clock

    from rrr3_bringup.cell import launch_parameter_values
    from rrr3_common.qos import EXIT_ACK_TIMEOUT_S, setpoint_qos
    from rrr3_msgs.msg import CartesianSetpoint

    values = launch_parameter_values(duration="1.0", timing="lockstep")
    script = tmp_path / "reader.py"
    script.write_text(READER)
    with Probe("ack_probe") as probe, Processes(exit_s=EXIT_S) as procs:
        seen = []
        probe.subscribe(CartesianSetpoint, "/setpoint",
                        lambda m: seen.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
                        setpoint_qos(2000))
        clock = probe.node.create_publisher(Clock, "/clock", 10)
        procs.node(tmp_path, "rrr3_control", "trajectory", "trajectory", values["trajectory"])
        procs.wait_line("trajectory", "ready", START_S, probe.spin)
        reader = procs.start("reader", [sys.executable, str(script)])
        procs.wait_line("reader", "window", START_S, probe.spin)
        reader.send_signal(signal.SIGSTOP)
        try:
            # /clock at t = 0.1 s until the trajectory has published up to t = 0.15 s (lookahead)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = 0, 100_000_000
            end = time.monotonic() + START_S
            while not (seen and max(seen) >= 0.149) and time.monotonic() < end:
                clock.publish(msg)
                probe.spin_for(0.05)
            assert seen and max(seen) >= 0.149, (max(seen, default=None), procs.report())
            t0 = time.monotonic()
            procs.signal("trajectory")
            if resume_after_s is not None:
                probe.spin_for(resume_after_s)
                reader.send_signal(signal.SIGCONT)
            code = procs.wait_exit("trajectory", EXIT_S, probe.spin)
            took = time.monotonic() - t0
            procs.wait_output_end(2.0, probe.spin, ["trajectory"])
        finally:
            reader.send_signal(signal.SIGCONT)
        assert code == 0, procs.report()
        warned = [ln for ln in procs.logs["trajectory"] if ACK_WARNING in ln]
        if resume_after_s is None:
            assert warned and "/setpoint" in warned[0], procs.report()
            assert took >= EXIT_ACK_TIMEOUT_S, took   # it waited its bound for the stopped reader
        else:  # (without the exit wait this case failed in 1 of 2 runs: what reached the stopped
            # reader's socket before the writer went can still be read; the case above always fails)
            procs.wait_line("reader", "got t = 0.15", START_S, probe.spin)
            assert not warned, procs.report()
        procs.interrupt_all()
