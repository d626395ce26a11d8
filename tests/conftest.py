"""Shared set-up of the cross-package tests (tests/).

* Puts ``tools/`` on ``sys.path`` so the tests resolve executables with the same code as
  ``tools/ros2run.py`` (the ament-index lookup ``ros2 run`` does).
* Isolates DDS traffic of this test session: unless the caller (tools/run_tests.sh) chose a
  ``ROS_DOMAIN_ID``, a free one is locked for the session's life (rrr3_bringup.isolation: flock on
  /tmp/rrr3_dds_domain_<id>.lock), and discovery is limited to this host, so parallel sessions on
  one machine (other engineers, CI, make demo) never share a domain. Subprocesses inherit it.
* Discovery shared by the tests, exposed as fixtures and parameters (test modules never import
  this file): ``workspace_packages`` (the packages of this repository's install space, from the
  ament index), ``declared_scripts`` (the console scripts the installed distributions declare),
  and the parameter ``workspace_executable`` = (package, executable) for every file in
  ``<prefix>/lib/<pkg>/``, as ``ros2 run`` resolves it.
* ``realtime_floor``: the machine's floor, measured once per session (the first test that asks):
  bench/bench_round_trip.py's ping / echo pair at 1 kHz for ``FLOOR_S`` on this session's DDS
  domain, under SCHED_FIFO as the real-time cell with ``realtime_priority:=40`` (its ``fifo``
  variant, no listener; normal scheduling where the OS refuses SCHED_FIFO, as the cell's
  children then keep it); its missed fraction and p99 tick lateness.
* ``graph``: an in-process node graph of the test's own, (context, executor, add(node) -> node)
  in a private rclpy.Context; every node destroyed and the context shut down afterwards.
"""
from __future__ import annotations

import os
import signal
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOOLS = os.path.join(REPO, "tools")
BENCH = os.path.join(REPO, "bench")
INSTALL_SPACE = os.path.realpath(os.path.join(REPO, "ros2_ws", "install"))
if TOOLS not in sys.path:
    sys.path.insert(0, TOOLS)

# A non-interactive shell starts a background job (`make test &`) with SIGINT ignored, and an
# ignored signal stays ignored across fork and exec: every process the tests start would ignore
# the SIGINT they send it (a Python child then has no KeyboardInterrupt; rclpy's handler only
# shuts down). Measured: tests/test_process_support.py failed so started, and passed in the
# foreground. The test processes start from the default disposition.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

if os.environ.get("PYTEST_XDIST_WORKER"):
    # a pytest-xdist worker (tools/run_tests.sh runs this suite so): a domain of the worker's own,
    # locked for its life, whatever ROS_DOMAIN_ID the controlling pytest process was given (that
    # one is held by the controller), so the workers of one run never see each other's graphs
    from rrr3_bringup.isolation import isolate

    os.environ.pop("ROS_DOMAIN_ID", None)
    isolate()
elif not os.environ.get("ROS_DOMAIN_ID", "").strip():
    # pytest run directly: a domain locked for this session's life, so concurrent sessions on
    # one machine never share it (rrr3_bringup.isolation)
    from rrr3_bringup.isolation import isolate

    isolate()
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
os.environ.setdefault("PYTHONUNBUFFERED", "1")

#: The Python packages of this repository (src/), in dependency order.
PY_PACKAGES = ("rrr3_model", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
               "rrr3_bringup", "rrr3_examples", "rrr3_testing")


def workspace_package_names() -> list[str]:
    """Names of the ament packages whose prefix lies in this repository's install space
    (ros2_ws/install).

    Raises a clear error when the workspace is not built/sourced (``make test`` does both).
    """
    from ament_index_python.packages import get_packages_with_prefixes

    pkgs = {name: prefix for name, prefix in get_packages_with_prefixes().items()
            if os.path.realpath(prefix).startswith(INSTALL_SPACE + os.sep)}
    if not pkgs:
        raise RuntimeError("no package of this repository is in the ament index: build the "
                           "workspace "
                           "and source tools/env.sh (make test does both)")
    return sorted(pkgs)


def installed_executables() -> list[tuple[str, str]]:
    """(package, executable) for every executable file in ``<prefix>/lib/<pkg>/`` of our
    packages."""
    from ros2run import list_executables

    return [(pkg, exe) for pkg in workspace_package_names() for exe in list_executables(pkg)]


def declared_console_scripts() -> dict[tuple[str, str], str]:
    """(package, executable) -> 'module:function' from the installed distributions' entry points."""
    import importlib.metadata as md

    out = {}
    for pkg in PY_PACKAGES:
        try:
            dist = md.distribution(pkg)
        except md.PackageNotFoundError:
            continue
        for ep in dist.entry_points:
            if ep.group == "console_scripts":
                out[(pkg, ep.name)] = ep.value
    return out


@pytest.fixture(scope="session")
def workspace_packages() -> list[str]:
    return workspace_package_names()


@pytest.fixture(scope="session")
def installed() -> list[tuple[str, str]]:
    return installed_executables()


@pytest.fixture(scope="session")
def declared_scripts() -> dict[tuple[str, str], str]:
    return declared_console_scripts()


@pytest.fixture(scope="session")
def py_packages() -> tuple[str, ...]:
    return PY_PACKAGES


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "workspace_executable" in metafunc.fixturenames:
        exes = installed_executables()
        metafunc.parametrize("workspace_executable", exes, ids=[f"{p}/{e}" for p, e in exes])


#: Under pytest-xdist (tools/run_tests.sh): the tests, or xdist groups, that the workers start
#: first, the longest first (``pytest --durations``; docs/testing.md). A worker that took one of
#: them last would end the run alone; started first, they run beside the many short tests. Node-id
#: prefixes relative to this folder; the other tests follow in collection order. A scheduling
#: hint: every collected test runs either way.
START_FIRST = (
    "test_core_purity.py",
    "test_isolation.py::test_two_reproduce_runs_at_once_give_the_solo_results",
    "test_clean_stop.py",
    "test_reproduction.py",
    "test_simulator_processes.py::test_a_stray_process_on_the_command_topic_is_refused",
    "test_isolation.py::test_two_namespaced_cells_side_by_side_on_one_domain",
    "test_controller_name.py",
    "test_cell_processes.py::test_a_short_lockstep_run_with_the_launch_files_parameters",
    "test_executables.py::test_executable_starts_and_stops_cleanly[rrr3_bringup/",
    "test_stray_burst.py",
    "test_cell_processes.py",
    "test_graph_processes.py",
    "test_cell_processes_orphans.py",
    "test_graph_by_hand.py",
    "test_standard_outputs.py",
    "test_cell_stop.py",
    "test_graph.py::test_lockstep_graph_equals_the_ros_free_closed_loop",
    "test_simulator_processes.py",
    "test_exit_acks.py",
)


def _start_rank(nodeid: str) -> int:
    path, _, name = nodeid.partition("::")
    rel = f"{os.path.basename(path)}::{name}"
    return next((k for k, prefix in enumerate(START_FIRST) if rel.startswith(prefix)),
                len(START_FIRST))


#: RRR3_TEST_PHASE (tools/run_tests.sh): 'parallel' runs the tests not marked ``serial`` (the
#: xdist pool), 'serial' only those (alone, after every other suite); unset: every test.
PHASES = ("parallel", "serial")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "serial: judges real-time behaviour (steps on time, a recorder keeping up with "
        "a 1 kHz graph): tools/run_tests.sh runs it alone, after the parallel suites, not beside "
        "other tests' processes on the 2 cores")


def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    phase = os.environ.get("RRR3_TEST_PHASE", "")
    if phase:
        if phase not in PHASES:
            raise pytest.UsageError(f"RRR3_TEST_PHASE={phase!r}: not one of {PHASES}")
        keep: list[pytest.Item] = []
        drop: list[pytest.Item] = []
        for item in items:
            serial = item.get_closest_marker("serial") is not None
            (keep if serial == (phase == "serial") else drop).append(item)
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
    if os.environ.get("PYTEST_XDIST_WORKER"):  # every worker sorts alike: one collection
        items.sort(key=lambda item: _start_rank(item.nodeid))


#: Seconds of 1 kHz stepping of the ``realtime_floor`` measurement (start-up comes on top).
FLOOR_S = 2.0


@pytest.fixture(scope="session")
def realtime_floor() -> dict:
    """{'missed_fraction', 'late_p99_ms', 'rtt_p99_ms', 'fifo', 'seconds'} of the floor (module
    docstring): bench_round_trip.run_variant itself, in the processes it starts and kills."""
    if BENCH not in sys.path:
        sys.path.insert(0, BENCH)
    import subprocess

    import bench_round_trip

    from rrr3_bringup.scheduling import set_fifo

    probe = subprocess.Popen(["sleep", "10"])  # where the OS refuses SCHED_FIFO, the cell too
    try:
        fifo = set_fifo(probe.pid, bench_round_trip.REALTIME_PRIORITY) == ""
    finally:
        probe.kill()
        probe.wait(timeout=10)
    r = bench_round_trip.run_variant(FLOOR_S, fifo=fifo, listeners=0)
    return {"missed_fraction": r["missed_fraction"], "late_p99_ms": r["late_p99_ms"],
            "rtt_p99_ms": r["rtt_p99_ms"], "fifo": fifo, "seconds": FLOOR_S}


@pytest.fixture
def graph():
    """(context, executor, add(node) -> node); every node destroyed, the context shut down."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    exe = SingleThreadedExecutor(context=ctx)
    nodes = []

    def add(node):
        nodes.append(node)
        exe.add_node(node)
        return node

    yield ctx, exe, add
    exe.shutdown(timeout_sec=1.0)
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)
