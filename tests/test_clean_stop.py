"""Clean stop (issue 8 item 3): SIGINT or SIGTERM at a random moment of a running multi-process
cell makes every executable exit 0 without a traceback, in lockstep and in real time.

Each trial starts the installed executables (resolved as ``ros2 run`` does) as separate OS
processes, each in its own process group, with the launch file's parameters
(``rrr3_bringup.cell.launch_parameter_values``) on a DDS domain of the trial's own: the trajectory,
the controller, the simulator and the recorder (bag in a temporary folder). Once the run is under
way (a probe in this process has seen ``/controller/status`` for a step > 0), every process gets
SIGINT or SIGTERM after its own uniformly random delay, independently of the others, so the signal
lands in a callback, in the executor's wait, while a peer is already gone, or in the teardown of a
peer. Checks per process: exit code 0 within EXIT_S of its signal, no ``Traceback`` and none of the
two known failures (``context is invalid``, ``failed to initialize wait set``) in its output.

TRIALS_PER_TIMING trials per timing (lockstep, realtime), two at a time (each on its own domain):
every executable is interrupted 2 x TRIALS_PER_TIMING times, half with SIGINT, half with SIGTERM.
Run parameters chosen so that only the signal ends a process: a long simulation (``duration``
DURATION_S), the lockstep ``command_timeout`` longer than the test (an interrupted controller
must not make the simulator stop with an error first), and in real time the robot at rest at its
home pose without disturbance (amplitude 0, disturbance none: an interrupted controller leaves
nothing that coasts or is pushed into a singularity; seen with the demo's harmonic disturbance: the
realtime simulator stopped at a singular pose, exit 1, before its own signal).
The controller's and the trajectory's ``name_check_wait`` is cut to 0.5 s to keep the test's wall
time down (one of each per domain). Every wait is bounded; only the process groups started here
are killed.
"""
from __future__ import annotations

import os
import queue
import random
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import yaml

from ros2run import find_executable

#: (package, executable, node name), in start order.
NODES = (("rrr3_control", "trajectory", "trajectory"), ("rrr3_control", "controller", "controller"),
         ("rrr3_sim", "simulator", "simulator"), ("rrr3_bringup", "recorder", "recorder"))
TIMINGS = ("lockstep", "realtime")
TRIALS_PER_TIMING = 5
PARALLEL = 2
DURATION_S = 600.0   # [s of simulation]: the run never ends by itself during a trial
READY_S = 90.0       # all processes ready and the run under way (numba cache loading, 2 busy cores)
DELAY_S = (0.0, 2.0)  # each process's signal delay after the run is under way [s wall]
EXIT_S = 15.0        # after a process's signal
KNOWN_FAILURES = ("Traceback (most recent call last)", "context is invalid",
                  "failed to initialize wait set")
#: Domains of their own: not conftest's (1..100) nor test_graph_processes' pick.
DOMAIN_BASE = 120 + os.getpid() % 50


def _reader(name, stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put((name, line.rstrip("\n")))


def _params(timing: str, tmp) -> dict:
    from rrr3_bringup.cell import launch_parameter_values

    values = launch_parameter_values(duration=str(DURATION_S), timing=timing)
    values["simulator"]["command_timeout"] = 1.0e4
    values["controller"]["name_check_wait"] = 0.5
    values["trajectory"]["name_check_wait"] = 0.5
    if timing == "realtime":
        from rrr3_model.params import load_robot_params

        home = [float(v) for v in load_robot_params().home_pose]
        values["trajectory"]["amplitude"] = 0.0
        values["trajectory"]["home_pose"] = home
        values["simulator"]["initial_pose"] = home
        values["simulator"]["initial_velocity"] = [0.0, 0.0, 0.0]
        values["simulator"]["disturbance.model"] = "none"  # nothing pushes a robot left alone
    values["recorder"] = {"output_dir": str(tmp / "bag"), "use_sim_time": False}
    return values


def _trial(timing: str, index: int, tmp_root) -> list:
    """One graph, each process interrupted once at its own random moment; returns a row per
    process: (name, signal, delay, step seen when signalled, exit code, output tail)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rrr3_common.qos import GRAPH_QOS
    from rrr3_msgs.msg import ControllerStatus

    rng = random.Random(1000 * TIMINGS.index(timing) + index)
    tmp = tmp_root / f"{timing}_{index}"
    tmp.mkdir()
    domain = DOMAIN_BASE + 2 * index + TIMINGS.index(timing) * 2 * TRIALS_PER_TIMING
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "PYTHONUNBUFFERED": "1",
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    values = _params(timing, tmp)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    probe = rclpy.create_node(f"clean_stop_probe_{timing}_{index}", context=ctx,
                              use_global_arguments=False)
    last_step = [-1]
    probe.create_subscription(ControllerStatus, "/controller/status",
                              lambda m: last_step.__setitem__(0, max(last_step[0], m.step)),
                              GRAPH_QOS)
    exe = SingleThreadedExecutor(context=ctx)
    exe.add_node(probe)
    lines: queue.Queue = queue.Queue()
    logs = {name: [] for _, _, name in NODES}
    procs = {}
    rows = []

    def pump(timeout: float) -> None:
        exe.spin_once(timeout_sec=timeout)
        while True:
            try:
                name, line = lines.get_nowait()
            except queue.Empty:
                return
            logs[name].append(line)

    try:
        for j, (pkg, exe_name, name) in enumerate(NODES):
            pfile = tmp / f"{name}.yaml"
            pfile.write_text(yaml.dump({"/**": {"ros__parameters": values[name]}}))
            cmd = [find_executable(pkg, exe_name), "--ros-args", "-r", f"__node:={name}",
                   "--params-file", str(pfile)]
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=env, start_new_session=True)  # its own process group
            procs[name] = p
            for stream in (p.stdout, p.stderr):
                threading.Thread(target=_reader, args=(name, stream, lines), daemon=True).start()
        deadline = time.monotonic() + READY_S
        while last_step[0] < 1 and time.monotonic() < deadline and all(
                p.poll() is None for p in procs.values()):
            pump(0.05)
        assert last_step[0] >= 1, (f"{timing} trial {index}: the run never got under way "
                                   f"(exit codes {[(n, p.poll()) for n, p in procs.items()]}):\n"
                                   + _tails(logs))
        t0 = time.monotonic()
        plan = sorted((rng.uniform(*DELAY_S), name,
                       signal.SIGINT if (index + j) % 2 == 0 else signal.SIGTERM)
                      for j, (_, _, name) in enumerate(NODES))
        sent = {}
        for delay, name, sig in plan:
            while time.monotonic() < t0 + delay:
                pump(min(0.02, max(0.0, t0 + delay - time.monotonic())))
            assert procs[name].poll() is None, (
                f"{timing} trial {index}: {name} ended (exit {procs[name].poll()}) before its "
                f"signal:\n" + _tails(logs))
            procs[name].send_signal(sig)
            sent[name] = (sig, delay, last_step[0], time.monotonic())
        for name, (sig, delay, step, at) in sent.items():
            p = procs[name]
            while p.poll() is None and time.monotonic() < at + EXIT_S:
                pump(0.05)
            rows.append([name, signal.Signals(sig).name, round(delay, 3), step, p.poll()])
        end = time.monotonic() + 5.0  # the last lines of every process
        while time.monotonic() < end and not all(p.poll() is not None for p in procs.values()):
            pump(0.05)
        time.sleep(0.2)
        pump(0.0)
        for row in rows:
            row.append("\n".join(logs[row[0]][-15:]))
            row.append([k for k in KNOWN_FAILURES if any(k in ln for ln in logs[row[0]])])
    finally:
        for p in procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)  # the group this trial created
                except ProcessLookupError:
                    pass
        for p in procs.values():
            try:
                p.wait(timeout=EXIT_S)
            except subprocess.TimeoutExpired:
                pass
        exe.shutdown(timeout_sec=1.0)
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return rows


def _tails(logs: dict) -> str:
    return "\n".join(f"--- {n}:\n" + "\n".join(v[-12:]) for n, v in logs.items())


def test_every_executable_stops_cleanly_on_sigint_or_sigterm_at_random_moments(tmp_path):
    trials = [(timing, i) for timing in TIMINGS for i in range(TRIALS_PER_TIMING)]
    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        results = list(pool.map(lambda t: (t, _trial(t[0], t[1], tmp_path)), trials))
    bad, per_exe = [], {}
    for (timing, i), rows in results:
        for name, sig, delay, step, rc, tail, failures in rows:
            per_exe.setdefault(name, []).append((timing, sig))
            if rc != 0 or failures:
                bad.append(f"{timing} trial {i}: {name} got {sig} {delay} s in (controller at step "
                           f"{step}): exit {rc}, {failures}\n{tail}")
    assert not bad, f"{len(bad)} unclean stop(s):\n" + "\n\n".join(bad)
    for name in (n for _, _, n in NODES):
        got = per_exe.get(name, [])
        assert len(got) == 2 * TRIALS_PER_TIMING, (name, got)
        assert {s for _, s in got} == {"SIGINT", "SIGTERM"} and {t for t, _ in got} == set(TIMINGS)
