"""``cell_processes``: the cell as separate OS processes.

Each test starts the installed executable (resolved as ``ros2 run`` resolves it) in a process
group of its own, bounds every wait and kills only that group in the end. Each test runs its
cell in a DDS domain locked for it (rrr3_bringup.isolation: the PID-derived domain of the session
can be another engineer's session's too, and a stray /clock breaks a lockstep start); the
namespaced run uses a namespace of its own on top.

* a short lockstep run with output_dir: exit 0; run.json names each child with exit code 0; the
  parameter files the children got equal the launch file's values for the same arguments
  (graph_parameters.launch_parameter_values); the recorder's bag exists; the simulator's counters
  (its summary_path) are in run.json;
* SIGINT or SIGTERM to cell_processes mid-run (namespaced: every child seen on the graph in that
  namespace first) is forwarded to every child; it exits within a bounded time, nothing is left
  running, run.json says interrupted, every child exits 0 without a traceback and so does
  cell_processes.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from process_support import finish, start_in_group
from ros2run import find_executable

RUN_S = 120.0    # start-up (four Python processes on two shared cores) and a short run
STOP_S = 40.0    # after SIGINT: the children's stop_timeout (15 s) and the supervisor's own exit


def _domain_env() -> dict:
    """The environment with a DDS domain locked for the calling test (held while it runs)."""
    from rrr3_bringup.isolation import isolate

    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    isolate(environ=env)
    return {**env, "PYTHONUNBUFFERED": "1"}


def _start(args: list, log: Path, env: dict) -> subprocess.Popen:
    cmd = [find_executable("rrr3_bringup", "cell_processes"), "--ros-args", *args]
    return start_in_group(cmd, env, stdout=open(log, "w"))


def _finish(proc: subprocess.Popen, timeout: float) -> int:
    return finish([proc], timeout)[0]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie is gone for our purposes
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_namespace_of_reads_the_remapping():
    from rrr3_bringup.cell_processes import namespace_of

    assert namespace_of(["x", "--ros-args", "-r", "__ns:=/cell2", "-p", "a:=1"]) == "/cell2"
    assert namespace_of(["x", "--ros-args", "--remap", "__ns:=cellB"]) == "/cellB"
    assert namespace_of(["x", "--ros-args", "-r", "cell_processes:__ns:=/c"]) == "/c"
    assert namespace_of(["x", "--ros-args", "-r", "__node:=other"]) == ""
    assert namespace_of(["x", "-r", "__ns:=/not_ros_args"]) == ""


def test_a_short_lockstep_run_with_the_launch_files_parameters(tmp_path):
    from rrr3_bringup.graph_parameters import launch_parameter_values

    out = tmp_path / "run"
    proc = _start(["-p", "duration:=0.2", "-p", "mode:=rac", "-p", "timing:=lockstep",
                   "-p", f"output_dir:={out}"], tmp_path / "cell_processes.log", _domain_env())
    rc = _finish(proc, RUN_S)
    text = (tmp_path / "cell_processes.log").read_text()
    assert rc == 0, text[-4000:]
    run = json.loads((out / "run.json").read_text())
    assert run["ok"] and run["error"] is None and run["interrupted"] is None, run
    assert set(run["children"]) == {"trajectory", "controller", "recorder", "simulator"}
    assert all(c["exit_code"] == 0 and not c["killed"] for c in run["children"].values()), run
    # lockstep (and the default realtime_priority 0): normal scheduling, as started
    assert {c["scheduling"] for c in run["children"].values()} == {"SCHED_OTHER"}, run
    pids = [c["pid"] for c in run["children"].values()]
    assert len(set(pids)) == 4 and not [p for p in pids if _alive(p)]
    # exactly the launch file's parameters for the same arguments
    expected = launch_parameter_values(duration="0.2", mode="rac", timing="lockstep",
                                       bag=str(out / "bag"),
                                       summary_path=str(out / "simulator_summary.json"))
    for name, values in expected.items():
        given = yaml.safe_load((out / "params" / f"{name}.yaml").read_text())
        assert given == {"/**": {"ros__parameters": values}}, name
    assert (out / "bag" / "metadata.yaml").is_file()
    assert "Traceback" not in text, text[-4000:]
    counters = run["simulator"]
    assert run["simulator_summary_missing"] is None, run
    assert counters["steps"] == 200 and counters["done"] is True and counters["error"] is None
    assert counters["rejected_commands"] == 0 and counters["missed_commands"] == 0
    # the bag's metrics with the divergence verdict
    assert run["metrics_error"] is None, run
    assert run["metrics"]["diverged"] is False and run["metrics"]["diverged_reason"] == ""
    assert 0.0 < run["metrics"]["rms_pos_err_m"] < 1e-2, run["metrics"]  # rac, 0.2 s


def test_a_realtime_run_without_a_recorder_takes_its_setpoints_in_windows(tmp_path):
    """Real time across processes without a recorder (docs/processes.md, "Setpoints ahead of
    need"): the controller takes windows only, no per-setpoint stream; the trajectory hears
    /clock at 50 Hz. Only the deliveries are checked (the children's exit lines), not the
    timing: on a loaded machine the platform may still coast into a singularity and the
    simulator stop early, so its step count, whatever it is, is the reference."""
    out = tmp_path / "run"
    proc = _start(["-p", "duration:=0.5", "-p", "mode:=rac", "-p", "timing:=realtime",
                   "-p", "record:=false", "-p", f"output_dir:={out}"], tmp_path / "cp.log",
                  _domain_env())
    _finish(proc, RUN_S)
    text = (tmp_path / "cp.log").read_text()
    run = json.loads((out / "run.json").read_text())
    assert set(run["children"]) == {"trajectory", "controller", "simulator"}, text[-4000:]
    assert {run["children"][n]["exit_code"] for n in ("trajectory", "controller")} == {0}, run
    steps = run["simulator"]["steps"]
    params = {n: yaml.safe_load((out / "params" / f"{n}.yaml").read_text())["/**"][
        "ros__parameters"] for n in ("simulator", "trajectory")}
    every = params["simulator"]["clock_decimation"]
    assert every == 20 and params["trajectory"]["stream"] is False, params
    logs = {n: (out / "logs" / f"{n}.log").read_text() for n in ("trajectory", "controller")}
    ctl = [ln for ln in logs["controller"].splitlines() if "received " in ln][-1]
    got = re.search(r"received (\d+) samples .*, (\d+) stream setpoints, (\d+) windows "
                    r"\((\d+) setpoints", ctl)
    assert got is not None, ctl
    samples, streamed, windows, in_windows = (int(g) for g in got.groups())
    assert streamed == 0 and windows >= 1 and in_windows >= steps, ctl
    assert windows <= 2 + steps // 100, ctl  # 10 Hz at 1 kHz, and the start window
    traj = [ln for ln in logs["trajectory"].splitlines() if "received " in ln][-1]
    heard = re.search(r"received (\d+) /clock", traj)
    assert heard is not None, traj
    clocks = int(heard.group(1))
    assert clocks <= 2 + steps // every, traj
    assert "stale setpoints so far" not in logs["controller"]
    assert "Traceback" not in text, text[-4000:]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_is_forwarded_and_a_namespace_moves_every_child(tmp_path, signum):
    import rclpy

    ns = f"/cp{os.getpid()}_{signum}"
    out = tmp_path / "run"
    env = _domain_env()
    proc = _start(["-r", f"__ns:={ns}", "-p", "duration:=30.0", "-p", "timing:=lockstep",
                   "-p", "record:=false", "-p", f"output_dir:={out}"], tmp_path / "cp.log", env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("cell_processes_probe", context=ctx, use_global_arguments=False)
    try:
        want = {("trajectory", ns), ("controller", ns), ("simulator", ns)}
        seen: set = set()
        deadline = time.monotonic() + RUN_S
        while not want <= seen and proc.poll() is None and time.monotonic() < deadline:
            seen = set(node.get_node_names_and_namespaces())
            time.sleep(0.2)
        log = (tmp_path / "cp.log").read_text()
        assert want <= seen, f"nodes seen {sorted(seen)}:\n{log[-3000:]}"
        assert not [n for n, s in seen if n in ("trajectory", "controller", "simulator")
                    and s == ns and (n, s) not in want]
        os.kill(proc.pid, signum)  # to cell_processes only: it forwards
        rc = _finish(proc, STOP_S)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    log = (tmp_path / "cp.log").read_text()
    run = json.loads((out / "run.json").read_text())
    name = signal.Signals(signum).name
    assert run["interrupted"] == name and run["namespace"] == ns, run
    assert set(run["children"]) == {"trajectory", "controller", "simulator"}
    for name, child in run["children"].items():
        assert child["signalled"] == signal.Signals(signum).name, (name, child)
        assert not _alive(child["pid"]), f"{name} still running"
    # mid-run, every child ready: each stops cleanly (executables contract 3), so does the cell
    codes = {n: c["exit_code"] for n, c in run["children"].items()}
    assert codes == {"trajectory": 0, "controller": 0, "simulator": 0}, (codes, log[-3000:])
    assert rc == 0 and run["ok"], (rc, run, log[-3000:])
    assert "Traceback (most recent call last)" not in log, log[-3000:]


@pytest.mark.serial  # the recorder keeps up with a 1 kHz graph in real time
def test_a_short_realtime_run_records_every_step_through_the_recorders_own_loop(tmp_path):
    """Real time across processes: with realtime_priority 40 the children, once ready, run
    under SCHED_FIFO (where the OS allows it, else the refusal is in run.json) and get the
    realtime graph
    parameters (controller,
    trajectory and recorder in their own loops: rrr3_common.own_loop) and the recorder, taking
    ~7000 messages a second from its own wait set, holds every step of every topic the
    simulator and the trajectory publish per step, from 0 to the simulator's last (its live
    coverage in the bag's metadata: no gap, nothing missing), whatever the run's own timing on a
    loaded machine. (Commands and controller statuses exist only for the samples the controller
    answered: in real time it skips the ones it was late for, newest_sample_only.)"""
    from rrr3_bringup.graph_parameters import launch_parameter_values

    out = tmp_path / "run"
    proc = _start(["-p", "duration:=0.5", "-p", "mode:=rac", "-p", "timing:=realtime",
                   "-p", "realtime_priority:=40", "-p", f"output_dir:={out}"],
                  tmp_path / "cell_processes.log", _domain_env())
    _finish(proc, RUN_S)
    text = (tmp_path / "cell_processes.log").read_text()
    run = json.loads((out / "run.json").read_text())
    assert run["children"]["recorder"]["exit_code"] == 0, text[-4000:]
    assert "Traceback" not in text, text[-4000:]
    expected = launch_parameter_values(duration="0.5", mode="rac", timing="realtime",
                                       bag=str(out / "bag"),
                                       summary_path=str(out / "simulator_summary.json"))
    for name in ("controller", "trajectory", "recorder"):
        assert expected[name]["own_loop"] is True, name
        given = yaml.safe_load((out / "params" / f"{name}.yaml").read_text())
        assert given == {"/**": {"ros__parameters": expected[name]}}, name
    steps = run["simulator"]["steps"]
    assert steps > 0, run
    # SCHED_FIFO (realtime_priority 40, rrr3_bringup.scheduling) where the OS allows it
    probe = subprocess.Popen(["sleep", "10"])
    try:
        from rrr3_bringup.scheduling import set_fifo

        allowed = set_fifo(probe.pid, 40) == ""
    finally:
        probe.kill()
        probe.wait(timeout=10)
    want = {"simulator": 40, "controller": 40, "trajectory": 39, "recorder": 38}
    for name, prio in want.items():
        got = run["children"][name]["scheduling"]
        if allowed:
            assert got == f"SCHED_FIFO {prio}", (name, got)
        else:
            assert got.startswith(f"SCHED_FIFO {prio} refused: "), (name, got)
    meta = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())
    live = json.loads(meta["rosbag2_bagfile_information"]["custom_data"]["rrr3_recorder.coverage"])
    for topic in ("/clock", "/actuators/state", "/platform/state", "/disturbance", "/setpoint"):
        cov = live["topics"][topic]
        assert cov["missing"] == 0 and cov["highest"] >= steps - 1, (topic, cov)
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    for topic in ("/clock", "/actuators/state", "/platform/state", "/disturbance"):
        assert counts[topic] >= steps, (topic, counts[topic], steps)  # >=: re-sent start samples
