"""Every executable of this workspace is found the way ``ros2 run`` finds it and honours the
executables contract (docs/architecture.md, "Executables contract").

Discovery: the packages of this repository in the ament index, their ``<prefix>/lib/<pkg>/``
executables (tools/ros2run.py, the same lookup ros2run does), and the console scripts each
installed distribution declares; both lists must agree. Each executable is started in a subprocess
with ``--ros-args -p smoke_test:=true`` and parameters that prove ``--ros-args`` reaches it (the
controller with ``-p mode:=rac``, not its YAML default, and says so; the simulator with a 10 ms
realtime run, so it must end by itself), must log ``ready`` within a bounded time and then exit
with code 0 on SIGINT, or, for a batch job, finish by itself with code 0. Each one also gets a bad
value and an unknown parameter name: it must log an error naming the parameter and exit with code
2, without a traceback (contract 5).
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import pytest
from process_support import Processes, wait_until
from ros2run import ExecutableNotFoundError, find_executable

#: Extra parameters per executable (on top of smoke_test:=true), each away from its YAML default,
#: and a log line that shows the node took it.
EXTRA_PARAMS = {("rrr3_control", "controller"): (["mode:=rac"], "controller ready: mode=rac"),
                ("rrr3_sim", "simulator"): (["timing:=realtime", "duration:=0.01"],
                                            "done: 10 steps")}
#: Executables that end by themselves (batch jobs, or a node given a finite run above).
ENDS_BY_ITSELF = {("rrr3_sim", "simulator"), ("rrr3_bringup", "cell"), ("rrr3_bringup", "report"),
                  ("rrr3_bringup", "reproduce"), ("rrr3_bringup", "sweep"),
                  ("rrr3_recording", "reindex"), ("rrr3_bringup", "cell_processes"),
                  ("rrr3_bringup", "play")}
#: One bad value per executable (wrong type or outside its bounds/choices) and the name to be named.
BAD_PARAMS = {("rrr3_sim", "simulator"): ("dt:=abc", "dt"),
              ("rrr3_control", "trajectory"): ("amplitude:=-1.0", "amplitude"),
              ("rrr3_control", "controller"): ("mode:=pid", "mode"),
              ("rrr3_bringup", "cell"): ("timing:=fast", "timing"),
              ("rrr3_bringup", "cell_processes"): ("stop_timeout:=0.0", "stop_timeout"),
              ("rrr3_recording", "recorder"): ("storage:=zip", "storage"),
              ("rrr3_bringup", "report"): ("smoke_test:=maybe", "smoke_test"),
              ("rrr3_bringup", "play"): ("rate:=0.0", "rate"),
              ("rrr3_recording", "reindex"): ("smoke_test:=maybe", "smoke_test"),
              ("rrr3_bringup", "reproduce"): ("duration:=abc", "duration"),
              ("rrr3_bringup", "sweep"): ("workers:=-1", "workers"),
              ("rrr3_examples", "foreign_pd"): ("kd:=[1.0, -2.0, 3.0]", "kd"),
              ("rrr3_bringup", "compare"): ("engine:=turbo", "engine")}
#: The executables docs/architecture.md declares: a floor for discovery, not its source.
REQUIRED = {("rrr3_sim", "simulator"), ("rrr3_control", "trajectory"),
            ("rrr3_control", "controller"),
            ("rrr3_bringup", "cell"), ("rrr3_recording", "recorder"), ("rrr3_bringup", "report"),
            ("rrr3_bringup", "reproduce"), ("rrr3_bringup", "sweep"),
            ("rrr3_bringup", "cell_processes")}
READY_S = 60.0   # numba compiles on first use: generous, but bounded
EXIT_S = 15.0
GRACE_S = 1.5    # after 'ready', time for a batch job to end by itself before it gets SIGINT
READY_LINE = re.compile(r"(^|[\]:]\s*)ready\s*$")


def test_discovery_agrees_with_the_declared_console_scripts(installed, declared_scripts):
    assert set(installed) == set(declared_scripts), (
        f"in lib/<pkg>/ but not declared: {sorted(set(installed) - set(declared_scripts))}; "
        f"declared but not installed: {sorted(set(declared_scripts) - set(installed))}")
    assert set(installed) >= REQUIRED, f"missing executables: {sorted(REQUIRED - set(installed))}"


def test_rrr3_model_is_in_the_index_without_executables(workspace_packages, installed):
    assert "rrr3_model" in workspace_packages
    assert not [e for e in installed if e[0] == "rrr3_model"]


def test_unknown_executable_is_reported_clearly():
    with pytest.raises(ExecutableNotFoundError, match="no executable 'no_such_exe'"):
        find_executable("rrr3_sim", "no_such_exe")
    with pytest.raises(ExecutableNotFoundError, match="not in the ament index"):
        find_executable("rrr3_no_such_package", "x")


def run_contract(cmd: list[str], ready_s: float = READY_S, exit_s: float = EXIT_S,
                 grace_s: float = GRACE_S,
                 interrupted: list | None = None) -> tuple[bool, int, list[str]]:
    """Start ``cmd`` (in a process group of its own, tests/process_support.py), wait (bounded)
    for a line ending in ``ready``, give it ``grace_s`` to finish by itself (a batch job), else
    SIGINT it; return (ready seen, exit code, output lines); appends True to ``interrupted``
    when it had to send SIGINT. Every wait is bounded; the group is killed if the process
    outlives ``exit_s`` after SIGINT (or never logs ready)."""
    with Processes(exit_s=exit_s) as procs:
        procs.start("exe", cmd)
        log = procs.logs["exe"]

        def seen_ready() -> bool:
            return any(READY_LINE.search(ln) for ln in list(log))

        wait_until(lambda: seen_ready() or procs.ended("exe"), ready_s)
        ready, eof = seen_ready(), procs.ended("exe")
        rc, note = None, []
        # a batch job may be finishing by itself: let it, then interrupt a running node
        if ready and procs.wait_exit("exe", grace_s) is None:
            procs.signal("exe", signal.SIGINT)
            if interrupted is not None:
                interrupted.append(True)
        if ready or eof:
            rc = procs.wait_exit("exe", exit_s)
            if rc is None:
                note = [f"<still running {exit_s} s after SIGINT: killed>"]
    # (leaving the block killed the group of a process still running)
    procs.wait_output_end(exit_s)
    return ready, procs.procs["exe"].returncode if rc is None else rc, list(log) + note


def test_executable_starts_and_stops_cleanly(workspace_executable, declared_scripts):
    pkg, exe = workspace_executable
    path = find_executable(pkg, exe)
    assert os.path.isfile(path) and os.access(path, os.X_OK)
    assert path.endswith(os.path.join("lib", pkg, exe))
    assert (pkg, exe) in declared_scripts

    extra, expected_line = EXTRA_PARAMS.get((pkg, exe), ([], None))
    params = ["smoke_test:=true", *extra]
    cmd = [path, "--ros-args", *[a for p in params for a in ("-p", p)]]
    interrupted: list = []
    # a job that must end by itself gets the time to do so (its teardown included)
    grace = EXIT_S if (pkg, exe) in ENDS_BY_ITSELF else GRACE_S
    ready, rc, log = run_contract(cmd, grace_s=grace, interrupted=interrupted)
    text = "\n".join(log[-40:])
    assert ready, f"{pkg}/{exe} did not log 'ready' within {READY_S} s (exit code {rc}):\n{text}"
    assert rc == 0, f"{pkg}/{exe} exited with {rc} after 'ready' (SIGINT or its own end):\n{text}"
    assert not [ln for ln in log if "Traceback (most recent call last)" in ln], \
        f"{pkg}/{exe} printed a traceback:\n{text}"
    if expected_line:
        assert any(expected_line in ln for ln in log), f"{pkg}/{exe} ignored {extra}:\n{text}"
    if (pkg, exe) in ENDS_BY_ITSELF:
        assert not interrupted, (f"{pkg}/{exe} did not end by itself within {grace} s of "
                                 f"'ready':\n{text}")


def _refused(pkg: str, exe: str, param: str) -> tuple[int, list[str]]:
    """Run the executable with ``-p param`` (and smoke_test); it must exit by itself (bounded)."""
    # (the first of two wins)
    smoke = [] if param.startswith("smoke_test:=") else ["-p", "smoke_test:=true"]
    cmd = [find_executable(pkg, exe), "--ros-args", *smoke, "-p", param]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=READY_S, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return proc.returncode, proc.stdout.splitlines()


@pytest.mark.parametrize("kind", ["bad_value", "unknown_name"])
def test_a_bad_or_unknown_parameter_is_an_error_naming_it(workspace_executable, kind):
    pkg, exe = workspace_executable
    param, name = BAD_PARAMS[(pkg, exe)] if kind == "bad_value" else ("Mode:=rac", "'Mode'")
    rc, log = _refused(pkg, exe, param)
    text = "\n".join(log[-30:])
    assert rc == 2, f"{pkg}/{exe} -p {param}: exit code {rc}, expected 2:\n{text}"
    errors = [ln for ln in log if ("[ERROR]" in ln or "error" in ln.lower()) and name in ln]
    assert errors, f"{pkg}/{exe} -p {param}: no error line naming {name}:\n{text}"
    assert not [ln for ln in log if "Traceback (most recent call last)" in ln], \
        f"{pkg}/{exe} -p {param} printed a traceback:\n{text}"
    assert not [ln for ln in log
                if ln.rstrip().endswith("ready")], f"{pkg}/{exe} started anyway:\n{text}"


# ---------------------------------------------------------------- the checker itself, on tiny nodes

_NODE = """
import sys, rclpy
from rclpy.executors import ExternalShutdownException
rclpy.init(args=sys.argv)
node = rclpy.create_node('probe')
node.declare_parameter('smoke_test', False)
assert node.get_parameter('smoke_test').value is True, 'parameter not passed'
{body}
"""


def _probe(body: str, **kw) -> tuple[bool, int, list[str]]:
    code = _NODE.format(body=body)
    return run_contract([sys.executable, "-c", code, "--ros-args", "-p", "smoke_test:=true"], **kw)


def test_checker_passes_a_node_that_honours_the_contract():
    # SIGINT may arrive the instant 'ready' is written: the log call sits inside the try too.
    ready, rc, log = _probe(
        "try:\n    node.get_logger().info('ready')\n    rclpy.spin(node)\n"
        "except (KeyboardInterrupt, ExternalShutdownException):\n    pass\n"
        "node.destroy_node()\nrclpy.try_shutdown()\n")
    assert ready and rc == 0, log


def test_checker_catches_a_node_that_never_logs_ready():
    ready, rc, log = _probe("node.get_logger().info('started')\nrclpy.spin(node)\n", ready_s=3.0)
    assert not ready
    assert rc != 0, log  # killed


def test_checker_lets_a_batch_job_finish_by_itself():
    ready, rc, log = _probe("print('job: ready', flush=True)\nrclpy.try_shutdown()\n")
    assert ready and rc == 0, log


def test_checker_catches_a_traceback_on_sigint():
    ready, rc, log = _probe("node.get_logger().info('ready')\nrclpy.spin(node)\n", grace_s=0.0)
    assert ready
    assert rc != 0 and any("KeyboardInterrupt" in ln for ln in log), log


# ------------------------------------------------------------------ packaging of the config YAML

def test_config_yaml_is_installed_as_package_data_and_in_share(py_packages):
    """Every src/<pkg>/<pkg>/config/**/*.yaml is in the installed Python package and in
    share/<pkg>/."""
    import glob
    import importlib.util

    from ament_index_python.packages import get_package_share_directory

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    checked = 0
    for pkg in py_packages:
        src_config = os.path.join(repo, "src", pkg, pkg, "config")
        sources = sorted(os.path.relpath(p, src_config)
                         for p in glob.glob(os.path.join(src_config, "**", "*.yaml"),
                                            recursive=True))
        spec = importlib.util.find_spec(pkg)
        assert spec is not None and spec.origin is not None, pkg
        installed_pkg = os.path.dirname(spec.origin)
        share = get_package_share_directory(pkg)
        for rel in sources:
            assert os.path.isfile(os.path.join(installed_pkg, "config",
                                               rel)), f"{pkg}: config/{rel} not package data"
            assert os.path.isfile(os.path.join(share, "config",
                                               rel)), f"{pkg}: config/{rel} not in {share}"
            checked += 1
    assert checked > 0, "no config YAML found in any package"
