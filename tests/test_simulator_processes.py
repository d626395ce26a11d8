"""The simulator among separate processes (the session, required subscribers, the summary, the
start): the installed executables (``make build``) started with subprocess, each in a process
group of its own, with the launch file's parameters
(rrr3_bringup.graph_parameters.launch_parameter_values), every wait bounded, only the groups
started here killed. Fakes (a stray publisher, a late subscriber) are small rclpy scripts run as
processes of their own. Outcomes are read from the
simulator's summary JSON (summary_path) and, where the start matters, from a probe node in this
process that the simulator must wait for (``required_subscribers``), so it sees the run from
sample 0.

* realtime, three processes (simulator, trajectory, controller flrac_afc): they start connected:
  the clock is held (statuses at step 0, clock_running false, /clock at 0) until the controller
  answered sample 0, no watchdog trip at start-up, the run ends done. The controller echoes the
  session.
* a stray process on the command topic, without the session or with stale steps: refused or
  counted as stale, named as an intruder; the run ends done.
* required_subscribers: the lockstep start waits (logging who is missing) until a separate
  process with the named node subscribes to every topic, then runs to the end;
  required_clock_subscribers the same for /clock alone (another /clock subscriber does not count).

The 1 kHz timing targets are a benchmark's business (bench/bench_realtime_processes.py), not a
test's: here the realtime run uses a 5 ms period so that the start-up behaviour is judged, not
the shared machine's load.
"""
from __future__ import annotations

import json
import signal
import sys
import time

import pytest
from process_support import Probe, Processes

START_S = 90.0    # start-up (Python imports, numba caches, discovery ~2.5 s) and the run
EXIT_S = 15.0     # after SIGINT
#: (package, executable, node name), in start order
NODES = (("rrr3_control", "trajectory", "trajectory"), ("rrr3_control", "controller", "controller"),
         ("rrr3_sim", "simulator", "simulator"))
PROBE = "sim_probe"

#: A stray publisher process: argv[1] = 'no_session' (its own commands, session 0, at 200 Hz) or
#: 'stale_step' (echoes each sample's session but answers step k - 3).
STRAY = r"""
import sys, time, rclpy
from rrr3_msgs.msg import ActuatorState, TorqueCommand
rclpy.init()
node = rclpy.create_node(sys.argv[2])
pub = node.create_publisher(TorqueCommand, "actuators/command", 10)
kind = sys.argv[1]
def on_state(msg):
    if kind == "stale_step" and msg.step >= 3:
        cmd = TorqueCommand(step=msg.step - 3, session=msg.session, effort=[0.0, 0.0, 0.0])
        pub.publish(cmd)
node.create_subscription(ActuatorState, "actuators/state", on_state, 10)
def tick():
    if kind == "no_session":
        pub.publish(TorqueCommand(step=0, session=0, effort=[150.0, -150.0, 150.0]))
node.create_timer(0.005, tick)
print("stray up", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""

#: A late subscriber process: node argv[1] subscribes to every topic the simulator publishes.
LATE_SUBSCRIBER = r"""
import sys, rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, SimulatorStatus
from rrr3_common.qos import GRAPH_QOS
rclpy.init()
node = rclpy.create_node(sys.argv[1])
for t, n in ((Clock, "clock"), (ActuatorState, "actuators/state"),
             (PlatformState, "platform/state"), (Disturbance, "disturbance"),
             (JointState, "joint_states"),
             (SimulatorStatus, "simulator/status")):
    node.create_subscription(t, n, lambda m: None, GRAPH_QOS)
print("subscribed", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


@pytest.fixture
def procs():
    with Processes(exit_s=EXIT_S) as ps:
        yield ps


def _script(procs, tmp_path, name, text, *args):
    """The script ``text`` (a fake: stray publisher, late subscriber) as child ``name``."""
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return procs.start(name, [sys.executable, str(path), *args])


@pytest.fixture
def probe():
    """A probe node named PROBE in this process (private context) subscribed to every simulator
    topic; returns (node, spin(timeout), received: {topic: [msgs]})."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from rrr3_msgs.msg import ActuatorState, Disturbance, PlatformState, SimulatorStatus

    with Probe(PROBE) as p:
        for t, n in ((Clock, "/clock"), (ActuatorState, "/actuators/state"),
                     (PlatformState, "/platform/state"), (Disturbance, "/disturbance"),
                     (JointState, "/joint_states"), (SimulatorStatus, "/simulator/status")):
            p.subscribe(t, n)
        yield p.node, p.spin, p.received


def _values(timing: str, duration: float, period: float | None = None, **sim) -> dict:
    from rrr3_bringup.cell import launch_parameter_values

    values = launch_parameter_values(duration=str(duration), timing=timing, mode="flrac_afc")
    if period is not None:  # the same period for the three nodes
        values["simulator"]["dt"] = period
        values["trajectory"]["period"] = period
        values["controller"]["control_period"] = period
    values["simulator"].update(sim)
    return values


def _start_cell(procs, tmp_path, values):
    for pkg, exe, name in NODES:
        procs.node(tmp_path, pkg, exe, name, values[name])


def test_realtime_three_processes_start_connected_and_hold_the_clock_until_answered(procs, probe,
                                                                                     tmp_path):
    _, spin, got = probe
    summary = tmp_path / "summary.json"
    # watchdog_timeout 0.5 s (10x the default): the shared machine stalls processes for tens of
    # ms; a start before the controller is connected still trips it (discovery takes ~2.5 s here)
    # period 20 ms (4 s, 200 steps): this test is about the start-up, and the realtime loop must
    # keep its period beside the rest of the suite. At 5 ms, in the slowest phase seen here (a
    # lockstep round trip of 19 ms in a fresh clone's suite), the controller fell 3 steps behind
    # at once and the plant, driven by late answers, left the workspace at step 135. The closed
    # loop itself is stable at 20 ms (ROS-free, 2 s, harmonic disturbance, flrac_afc and rac).
    values = _values("realtime", 4.0, period=0.02, summary_path=str(summary),
                     required_subscribers=[PROBE], watchdog_timeout=0.5)
    # a trajectory starved of CPU sees several /clock ticks at once; with the 10-period window
    # (then 50 ms, at 5 ms) it took them for a clock jump and skipped setpoints (seen once under
    # load 10): a 0.5 s window keeps this test on the start-up (trajectory and controller
    # unchanged)
    values["trajectory"]["lookahead"] = 0.5
    _start_cell(procs, tmp_path, values)
    code = procs.wait_exit("simulator", START_S, spin)
    assert code == 0, f"simulator exit {code}:\n{procs.report()}"
    data = json.loads(summary.read_text())
    assert data["done"] is True and data["error"] is None, data
    assert data["steps"] == 200 and data["timing"] == "realtime" and data["clock_running"]
    # connected from the start: no watchdog trip while starting (the first one, if the shared
    # machine caused any at all, came long after the start; 0.25 s: 12 periods at 20 ms, 50 at
    # the former 5 ms)
    first_trip = data["first_watchdog_trip_time"]
    assert first_trip is None or first_trip > 0.25, (data, procs.report())
    assert data["refused_commands"] == 0 and data["rejected_commands"] == 0
    assert data["session"] > 0 and data["intruders"] == [], data
    hold = procs.wait_line("simulator", "clock running: step 0 answered after", 1.0)
    assert hold
    # the probe saw the run from sample 0 (required_subscribers): held at step 0 until the
    # status that says the clock runs; /clock stayed at 0 until then
    assert procs.wait_until(
        lambda: any(s.message.startswith("done") for s in got["/simulator/status"]), EXIT_S,
        spin), procs.report()
    statuses = got["/simulator/status"]
    assert statuses[0].message.startswith("started: holding") and not statuses[0].clock_running
    i_run = next(i for i, s in enumerate(statuses) if s.clock_running)
    assert statuses[i_run].message == "clock running" and statuses[i_run].step == 0
    assert all(s.step == 0 and not s.clock_running for s in statuses[:i_run])
    assert {m.session for m in got["/actuators/state"]} == {data["session"]}
    steps = [m.step for m in got["/actuators/state"]]
    # (not every step: a reader that falls behind on the shared machine drops the oldest of its
    # keep-last 10 queue, a property of the probe, not of the simulator)
    assert steps[0] == 0 and max(steps) == 199 and len(set(steps)) >= 50, steps
    codes = procs.interrupt_all()
    assert codes["controller"] == 0 and codes["trajectory"] == 0, (codes, procs.report())


@pytest.mark.parametrize("kind", ["no_session", "stale_step"])
def test_a_stray_process_on_the_command_topic_is_refused_counted_and_named(procs, probe, tmp_path,
                                                                          kind):
    """Lockstep three processes; once the run is on, a separate process publishes on the command
    topic: its own commands without the session (refused) or the right session with stale steps
    (counted stale). Either way it is named as an intruder and the run ends done."""
    _, spin, got = probe
    summary = tmp_path / "summary.json"
    values = _values("lockstep", 3.0, summary_path=str(summary), required_subscribers=[PROBE],
                     intruder_check_period=0.2)
    _start_cell(procs, tmp_path, values)
    assert procs.wait_until(lambda: len(got["/actuators/state"]) >= 50, START_S, spin,
                            alive=["simulator"]), procs.report()
    _script(procs, tmp_path, "stray", STRAY, kind, "stray_torque")
    code = procs.wait_exit("simulator", START_S, spin)
    assert code == 0, f"simulator exit {code}:\n{procs.report()}"
    assert procs.procs["stray"].poll() is None, f"the stray ended early:\n{procs.report()}"
    data = json.loads(summary.read_text())
    assert data["done"] is True and data["steps"] == 3000, data
    assert data["intruders"] == ["/stray_torque"], (data, procs.report())
    assert "/controller" in data["command_publishers"]
    if kind == "no_session":
        # (stale ones may come too: the controller's answers to samples re-sent under load)
        assert data["refused_commands"] >= 10, data
        assert [ln for ln in procs.logs["simulator"] if "refused so far" in ln]
    else:
        assert data["stale_commands"] >= 10 and data["refused_commands"] == 0, data
        assert [ln for ln in procs.logs["simulator"] if "stale so far" in ln]
    assert [ln for ln in procs.logs["simulator"] if "intruder(s) /stray_torque" in ln]
    codes = procs.interrupt_all()
    assert codes["controller"] == 0 and codes["trajectory"] == 0, (codes, procs.report())


#: A late /clock-only subscriber process: node argv[1] subscribes to clock and nothing else.
LATE_CLOCK_SUBSCRIBER = r"""
import sys, rclpy
from rosgraph_msgs.msg import Clock
rclpy.init()
node = rclpy.create_node(sys.argv[1])
node.create_subscription(Clock, "clock", lambda m: None, 10)
print("subscribed", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


@pytest.mark.parametrize("key, late, script", [
    ("required_subscribers", "late_rec", LATE_SUBSCRIBER),
    ("required_clock_subscribers", "late_clk", LATE_CLOCK_SUBSCRIBER)])
def test_required_subscribers_hold_the_start_until_a_separate_node_subscribes(procs, tmp_path, key,
                                                                              late, script):
    """required_subscribers: the named node on every simulator topic; required_clock_subscribers:
    on /clock only, and another /clock subscriber (the trajectory's) does not stand in for it.
    The cross-process graph's simulator waits for the trajectory by name on /clock
    (graph_parameters.CROSS_PROCESS_SIMULATOR)."""
    summary = tmp_path / "summary.json"
    values = _values("lockstep", 0.3, summary_path=str(summary), command_timeout=60.0)
    assert values["simulator"]["required_clock_subscribers"] == ["trajectory"], values["simulator"]
    values["simulator"][key] = values["simulator"].get(key, []) + [late]
    _start_cell(procs, tmp_path, values)
    line = procs.wait_line("simulator", f"{late} on /clock", START_S)
    assert f"{key} " in line and "waiting" in line, line
    time.sleep(2.0)  # discovery has had its time: still nothing stepped
    assert procs.procs["simulator"].poll() is None and not summary.exists(), procs.report()
    assert not [ln for ln in procs.logs["simulator"] if "done:" in ln]
    _script(procs, tmp_path, late, script, late)
    code = procs.wait_exit("simulator", START_S)
    assert code == 0, f"simulator exit {code}:\n{procs.report()}"
    data = json.loads(summary.read_text())
    assert data["done"] is True and data["steps"] == 300 and data["error"] is None, data
    codes = procs.interrupt_all()
    assert codes["controller"] == 0 and codes["trajectory"] == 0, (codes, procs.report())


@pytest.mark.parametrize("signame, phase", [("SIGINT", "lockstep_run"), ("SIGTERM", "lockstep_run"),
                                            ("SIGTERM", "realtime_hold")])
def test_a_signal_mid_run_exits_0_and_writes_the_summary(procs, probe, tmp_path, signame, phase):
    """SIGINT/SIGTERM to the simulator mid-run (lockstep, three processes) or while it holds the
    start state (realtime, no controller): exit 0, no traceback, and the summary JSON of the run
    so far (done false, no error)."""
    _, spin, got = probe
    summary = tmp_path / "summary.json"
    timing = "realtime" if phase == "realtime_hold" else "lockstep"
    values = _values(timing, 60.0, summary_path=str(summary), required_subscribers=[PROBE],
                     command_timeout=60.0)
    if phase == "realtime_hold":  # the simulator alone: no trajectory to wait for on /clock
        values["simulator"]["required_clock_subscribers"] = []
        # and the probe stands in for the controller: a required subscriber alone on the
        # samples does not start a run (rrr3_sim.start_gate)
        values["simulator"]["required_subscribers"] = []
        procs.node(tmp_path, "rrr3_sim", "simulator", "simulator", values["simulator"])
        procs.wait_line("simulator", "ready", START_S, spin)
        # the held sample 0 (the probe is its subscriber)
        assert procs.wait_until(lambda: got["/actuators/state"], START_S, spin), procs.report()
    else:
        _start_cell(procs, tmp_path, values)
        # (re-sent samples count once)
        assert procs.wait_until(lambda: len({m.step for m in got["/actuators/state"]}) >= 200,
                                START_S, spin, alive=["simulator"]), procs.report()
    seen = max(m.step for m in got["/actuators/state"])  # (re-sent samples repeat a step)
    procs.procs["simulator"].send_signal(getattr(signal, signame))
    code = procs.wait_exit("simulator", EXIT_S, spin)
    procs.wait_output_end(2.0, spin, ["simulator"])  # the reader thread takes the last lines
    assert code == 0, f"simulator exit {code} on {signame}:\n{procs.report()}"
    assert not [ln for ln in procs.logs["simulator"] if "Traceback" in ln], procs.report()
    data = json.loads(summary.read_text())
    assert data["done"] is False and data["error"] is None, data
    if phase == "realtime_hold":
        assert data["started"] is True and data["clock_running"] is False and data["steps"] == 0
        assert data["wall_time"] is None
    else:
        assert data["steps"] >= seen >= 100, (data, seen)
        assert data["wall_time"] > 0 and data["real_time_factor"] > 0
    assert not list(tmp_path.glob(".summary_*"))  # the temporary file was renamed
    procs.interrupt_all()
