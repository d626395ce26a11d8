"""foreign_pd, the controller node of one's own: it imports nothing of the project, its kinematics
match the model's, its parameters behave as declared, and it drives the simulator as a separate
process in lockstep (every step answered, no stale or refused command, the butterfly tracked) and
in real time (the simulator takes its commands; the missed fraction is reported, not asserted
tightly: real time on a shared 2-core machine).

The graph tests start the installed executables (simulator, trajectory, foreign_pd) as
separate processes, each in a process group of its own, with bounded waits; only those groups
are signalled or killed. The DDS domain is the session's own (conftest.py, rrr3_bringup.isolation).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rrr3_bringup.cell import launch_parameter_values
from rrr3_bringup.cell_processes import find_executable

PROJECT = {"rrr3_bringup", "rrr3_common", "rrr3_control", "rrr3_model", "rrr3_recording",
           "rrr3_sim", "rrr3_study", "rrr3_testing"}
RUN_S = 120.0     # start-up of three processes on two shared cores (discovery, numba cache), run
EXIT_S = 15.0     # a process's exit after SIGINT (the simulator's ack wait is 4 s)
PROBE = "foreign_pd_probe"
#: RMS platform position error of foreign_pd's defaults (kp 2000, kd 60) over the first 0.4 s of
#: the butterfly without disturbance: 0.16 mm, the ROS-free plant stepped with pd_torque
#: (measured); the bound leaves a factor of 3.
RMS_BOUND_M = 0.5e-3
#: Real time on a loaded machine: answers come late or not at all (the simulator holds the last
#: torque, the watchdog zeros it after 50 ms of silence). Offline, the default gains tolerate a
#: constant delay of 12 ms and diverge at 25 ms; 500 / 20 stayed stable at 25 ms. These, softer
#: still (natural frequency ~14 rad/s against M's 0.33-1.27 kg m^2), keep the loop stable under
#: the longer stalls of a loaded suite: the test is about the protocol in real time, not tracking.
REALTIME_GAINS = {"kp": [100.0, 100.0, 100.0], "kd": [10.0, 10.0, 10.0]}


def test_the_node_imports_only_rclpy_the_messages_and_numpy() -> None:
    code = ("import sys, rrr3_examples.foreign_pd_node; "
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    assert "rclpy" in out and "rrr3_msgs" in out and "numpy" in out, out
    assert not PROJECT & set(out), sorted(PROJECT & set(out))


def test_its_kinematics_and_geometry_are_the_models() -> None:
    from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
    from rrr3_examples import foreign_pd_node as fpd
    from rrr3_model.kinematics import inverse_kinematics, jacobian
    from rrr3_model.params import load_robot_params

    robot = load_robot_params()
    g = {n: v[0] for n, v in fpd.PARAMETERS.items()}
    for name in ("l1", "l2", "l3", "base_x", "base_y", "platform_joint_offsets",
                 "working_modes"):
        np.testing.assert_array_equal(g[name], getattr(robot, name), name)
    traj = ButterflyTrajectory(load_trajectory_params(robot_params=robot))
    rng = np.random.default_rng(1)
    for t in np.linspace(0.0, 5.0, 11):
        sp = traj.setpoint(t)
        vel = sp.velocity + rng.normal(0.0, 0.2, 3)  # every term of the rate, phi' included
        theta, rate = fpd.joint_setpoint(g, sp.pose, vel)
        turns = (np.array(theta) - inverse_kinematics(robot, sp.pose)) / (2 * np.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)
        np.testing.assert_allclose(rate, jacobian(robot, sp.pose) @ vel, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="out of reach"):
        fpd.joint_setpoint(g, [5.0, 5.0, 0.0], [0.0, 0.0, 0.0])


def test_its_parameters_are_declared_checked_and_read_only_where_they_should_be() -> None:
    import rclpy
    from rclpy.parameter import Parameter

    from rrr3_examples.foreign_pd_node import ForeignPD

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = ForeignPD(context=ctx, parameter_overrides=[Parameter("kp", value=[1.0, 2.0, 3.0])])
        try:
            assert list(node.g["kp"]) == [1.0, 2.0, 3.0]
            assert node.describe_parameter("kd").description.endswith("[N m s/rad]")
            assert node.set_parameters([Parameter("kd", value=[5.0, 5.0, 5.0])])[0].successful
            assert list(node.g["kd"]) == [5.0, 5.0, 5.0]
            bad = node.set_parameters([Parameter("kp", value=[1.0, 2.0])])[0]
            assert not bad.successful and "3 values, finite and >= 0" in bad.reason, bad
            bad = node.set_parameters([Parameter("torque_limit", value=-1.0)])[0]
            assert not bad.successful, bad
            assert not node.set_parameters([Parameter("l1", value=0.5)])[0].successful
            assert list(node.g["kp"]) == [1.0, 2.0, 3.0]
            assert node.g["l1"] == 0.4 and node.g["torque_limit"] == 200.0
        finally:
            node.destroy_node()
        for bad in (Parameter("Kp", value=[1.0, 2.0, 3.0]),
                    Parameter("kd", value=[1.0, -2.0, 3.0])):
            with pytest.raises(ValueError, match="unknown parameter|finite and >= 0"):
                ForeignPD(context=ctx, parameter_overrides=[bad])
    finally:
        rclpy.try_shutdown(context=ctx)


# ---- the graph as separate processes ------------------------------------------------------------
class Graph:
    """Children by name, each in a process group of its own, output to a file; ``close()``
    signals (SIGINT, a bounded wait, then SIGKILL) only the groups started here."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.procs: dict[str, subprocess.Popen] = {}
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1"}

    def start(self, package: str, executable: str, name: str, values: dict[str, Any]) -> None:
        params = self.folder / f"{name}.yaml"
        params.write_text(yaml.dump({"/**": {"ros__parameters": values}}))
        cmd = [find_executable(package, executable), "--ros-args", "-r", f"__node:={name}",
               "--params-file", str(params)]
        log = open(self.folder / f"{name}.log", "w")  # noqa: SIM115 (the child keeps it)
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                            env=self.env, start_new_session=True)
        log.close()

    def log(self, name: str) -> str:
        return (self.folder / f"{name}.log").read_text()

    def report(self) -> str:
        return "\n".join(f"--- {n} (exit {p.poll()}):\n" + "\n".join(self.log(n).splitlines()[-20:])
                         for n, p in self.procs.items())

    def stop(self, name: str) -> int | None:
        """SIGINT to ``name``, its exit code within EXIT_S (None: killed)."""
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            return p.wait(timeout=EXIT_S)
        except subprocess.TimeoutExpired:
            self.kill(p)
            return None

    @staticmethod
    def kill(p: subprocess.Popen) -> None:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=EXIT_S)

    def close(self) -> None:
        for p in self.procs.values():
            self.kill(p)


@contextlib.contextmanager
def graph(folder: Path, timing: str, duration: float, simulator: dict[str, Any],
          foreign_pd: dict[str, Any] | None = None) -> Iterator[Graph]:
    """trajectory, foreign_pd, then the simulator (the launch file's parameters for ``timing``
    and ``duration``, no disturbance, ``simulator`` on top); the summary in folder/summary.json."""
    values = launch_parameter_values(disturbance="none", duration=str(duration), timing=timing,
                                     summary_path=str(folder / "summary.json"))
    # foreign_pd reads the per-setpoint stream; in real time the launch file's trajectory
    # publishes windows only (docs/extending.md, "Topics and types")
    trajectory = {**values["trajectory"], "stream": True}
    g = Graph(folder)
    try:
        g.start("rrr3_control", "trajectory", "trajectory", trajectory)
        g.start("rrr3_examples", "foreign_pd", "foreign_pd", foreign_pd or {})
        g.start("rrr3_sim", "simulator", "simulator", {**values["simulator"], **simulator})
        yield g
    finally:
        g.close()


def wait_for(p: subprocess.Popen, bound_s: float, spin=None) -> int | None:
    deadline = time.monotonic() + bound_s
    while p.poll() is None and time.monotonic() < deadline:
        spin(0.02) if spin else time.sleep(0.05)
    return p.poll()


def end_of_run(g: Graph, spin=None) -> dict[str, Any]:
    """The simulator's exit (0), then foreign_pd and the trajectory stopped by SIGINT (0 each),
    no traceback anywhere; returns the simulator's summary."""
    code = wait_for(g.procs["simulator"], RUN_S, spin)
    assert code == 0, f"simulator exit {code}:\n{g.report()}"
    for name in ("foreign_pd", "trajectory"):
        assert g.stop(name) == 0, f"{name} did not end 0 on SIGINT:\n{g.report()}"
    assert "Traceback" not in "".join(g.log(n) for n in g.procs), g.report()
    return json.loads((g.folder / "summary.json").read_text())


def test_it_drives_the_simulator_in_lockstep_and_tracks_the_butterfly(tmp_path: Path) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from rrr3_msgs.msg import (
        ActuatorState,
        CartesianSetpoint,
        Disturbance,
        PlatformState,
        SimulatorStatus,
    )

    steps = 400
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node(PROBE, context=ctx, use_global_arguments=False)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    actual: dict[int, np.ndarray] = {}
    desired: dict[int, np.ndarray] = {}

    def keep(into: dict[int, np.ndarray]) -> Any:
        def on_msg(m: Any) -> None:
            into[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = m.pose[:2]
        return on_msg

    probe.create_subscription(PlatformState, "/platform/state", keep(actual),
                              QoSProfile(depth=1000))
    probe.create_subscription(CartesianSetpoint, "/setpoint", keep(desired),
                              QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    # the simulator starts once the probe is on every topic it publishes (required_subscribers)
    for typ, topic in ((Clock, "/clock"), (ActuatorState, "/actuators/state"),
                       (Disturbance, "/disturbance"), (JointState, "/joint_states"),
                       (SimulatorStatus, "/simulator/status")):
        probe.create_subscription(typ, topic, lambda _m: None, 10)
    try:
        with graph(tmp_path, "lockstep", steps * 1e-3,
                   {"required_subscribers": [PROBE], "resend_period": 1.0}) as g:
            summary = end_of_run(g, lambda t: ex.spin_once(timeout_sec=t))
            deadline = time.monotonic() + 10.0
            while len(actual) < steps and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            fpd_log = g.log("foreign_pd")
    finally:
        ex.shutdown(timeout_sec=1.0)
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert summary["done"] and summary["steps"] == steps and summary["error"] is None, summary
    for key in ("rejected_commands", "refused_commands", "stale_commands", "missed_commands"):
        assert summary[key] == 0, (key, summary)
    assert summary["intruders"] == [] and summary["command_publishers"] == ["/foreign_pd"], summary
    answered = re.search(r"answered (\d+) samples, held a setpoint (\d+) times", fpd_log)
    assert answered and int(answered.group(1)) >= steps and answered.group(2) == "0", fpd_log
    common = sorted(set(actual) & set(desired))
    assert len(common) >= steps, (len(actual), len(desired))
    err = np.array([np.hypot(*(actual[k] - desired[k])) for k in common])
    rms = float(np.sqrt(np.mean(err ** 2)))
    print(f"foreign_pd lockstep: {len(common)} steps, RMS position error {rms * 1e3:.3f} mm, "
          f"max {err.max() * 1e3:.3f} mm, real-time factor {summary['real_time_factor']:.2f}")
    assert rms < RMS_BOUND_M, rms
    # lockstep: the run across processes is the ROS-free loop of the same law, step for step
    ref = reference_run(steps)
    gap = max(float(np.abs(actual[k] - ref[k]).max()) for k in ref)
    assert gap < 1e-9, gap


def reference_run(steps: int) -> dict[int, np.ndarray]:
    """Platform (x, y) by stamp [ns] of the plant stepped in this process with foreign_pd's law
    (defaults) on the trajectory's setpoints: the demo's start state, no disturbance."""
    import dataclasses
    from types import SimpleNamespace as Msg

    from rrr3_common.stamps import stamp_ns
    from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params
    from rrr3_examples.foreign_pd_node import PARAMETERS, pd_torque
    from rrr3_model.params import load_robot_params
    from rrr3_sim.plant import Plant, load_plant_config
    from rrr3_study.scenario import resolve

    robot, rs = load_robot_params(), resolve("demo", disturbance="none")
    plant = Plant(dataclasses.replace(load_plant_config(), initial_pose=tuple(rs.start_pose),
                                      initial_velocity=tuple(rs.start_velocity)), robot)
    traj = ButterflyTrajectory(load_trajectory_params(robot_params=robot))
    g = {n: v[0] for n, v in PARAMETERS.items()}
    out = {}
    for k in range(steps + 1):
        s, sp = plant.sensors(), traj.setpoint(k * plant.config.dt)
        out[stamp_ns(k * plant.config.dt)] = plant.state.pose[:2]
        if k < steps:
            plant.step(np.array(pd_torque(g, Msg(position=s.joint_position,
                                                  velocity=s.joint_velocity),
                                          Msg(pose=sp.pose, velocity=sp.velocity))))
    return out


def test_it_drives_the_simulator_in_real_time(tmp_path: Path) -> None:
    steps = 500
    with graph(tmp_path, "realtime", steps * 1e-3, {}, REALTIME_GAINS) as g:
        s = end_of_run(g)
        sim_log = g.log("simulator")
    assert s["done"] and s["steps"] == steps and s["error"] is None and s["clock_running"], s
    assert s["refused_commands"] == 0 and s["rejected_commands"] == 0, s
    assert s["intruders"] == [] and s["command_publishers"] == ["/foreign_pd"], s
    # its answer to sample 0 started the clock, and the simulator paired with it
    assert "clock running: step 0 answered" in sim_log and "paired with /foreign_pd" in sim_log
    answered = steps - s["missed_commands"]
    print(f"foreign_pd real time: {answered} of {steps} steps answered in time "
          f"({s['missed_commands'] / steps:.1%} missed), stale {s['stale_commands']}, "
          f"deadline misses {s['deadline_misses']}, watchdog trips {s['watchdog_trips']}, "
          f"rtf {s['real_time_factor']:.2f}, lateness [ms] p50 {s['lateness_p50_ms']:.2f} "
          f"p99 {s['lateness_p99_ms']:.2f} max {s['lateness_max_ms']:.2f}")
