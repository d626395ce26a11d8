"""What the process tests of tests/ share: children in process groups of their own, bounded waits,
a bounded teardown that signals only what the test started, and probe nodes.

* ``start_in_group(cmd)``: a child in a process group of its own (``start_new_session``: the
  group's id is the child's PID), stdout and stderr merged; ``kill_group`` / ``stop`` /
  ``finish``: the teardown (SIGINT, a bounded wait, SIGKILL to the group), by PID only.
* ``Processes``: the children of one test by name, their output lines collected by reader
  threads (``logs[name]``), bounded waits for a line, an exit, the end of the output or a
  condition (each optionally spinning a probe meanwhile), ``report()`` of the tails, and
  ``close()``: SIGKILL to every group still running.
* ``Probe``: a node in an rclpy context of its own (optionally on a given DDS domain) with
  subscriptions that keep their samples per topic (or call a callback).
* ``params_file`` / ``node_command``: a node's parameters and command line as launch_ros gives
  them (``--ros-args -r __node:=<name> --params-file <file>``, the file
  ``{'/**': {'ros__parameters': values}}``), the executable resolved as ``ros2 run`` does.
* ``own_domain()``: a DDS domain locked for one trial (a ``with`` block), released after it.

Not a test module (no ``test_`` prefix); imported by the test modules of tests/ (pytest puts the
folder on sys.path). The package suites under src/<pkg>/test cannot import it (a suite of their
own, this folder is neither on their path nor installed).
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Self

import yaml

__all__ = ["EXIT_S", "Probe", "Processes", "domain_env", "finish", "kill_group", "node_command",
           "own_domain", "params_file", "start_in_group", "stop", "wait_until"]

#: Default bound of a wait for a process to end after its signal [s wall].
EXIT_S = 15.0
#: A spin or sleep between two looks at what is awaited [s wall].
STEP_S = 0.05

Spin = Callable[[float], Any]


def start_in_group(cmd: Sequence[str], env: Mapping[str, str] | None = None,
                   stdout: Any = subprocess.PIPE) -> subprocess.Popen:
    """``cmd`` in a process group of its own, stderr into stdout (a pipe of text lines, or the
    file object given as ``stdout``); env: the whole environment (os.environ when None)."""
    return subprocess.Popen(list(cmd), stdout=stdout, stderr=subprocess.STDOUT, text=True,
                            env=None if env is None else dict(env), start_new_session=True)


@contextlib.contextmanager
def own_domain() -> Iterator[int]:
    """A DDS domain for one trial of a test: locked by this process (rrr3_bringup.isolation) while
    the ``with`` block runs (its processes and probe end inside it), released afterwards, so that
    the trials of a long session do not hold a domain each until the session ends."""
    from rrr3_bringup.isolation import isolate, release

    domain = isolate(environ={}).domain_id
    try:
        yield domain
    finally:
        release(domain)


def domain_env(domain_id: int) -> dict[str, str]:
    """The environment entries that put a child on DDS domain ``domain_id``, this host only."""
    return {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def _sigkill_group(proc: subprocess.Popen) -> None:
    """SIGKILL to the process group of ``proc`` (made by start_in_group: its id is proc's PID)
    when proc still runs (a group whose leader has been reaped is never signalled)."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


def kill_group(proc: subprocess.Popen, exit_s: float = EXIT_S) -> int | None:
    """SIGKILL to the process group of ``proc`` when proc still runs, then a wait of at most
    ``exit_s``; returns the exit code (None: still there)."""
    _sigkill_group(proc)
    try:
        return proc.wait(timeout=exit_s)
    except subprocess.TimeoutExpired:
        return None


def stop(proc: subprocess.Popen, exit_s: float = EXIT_S, sig: int = signal.SIGINT) -> int | None:
    """``sig`` (SIGINT) to ``proc`` when it still runs, a wait of at most ``exit_s``, then
    kill_group if it is still there; returns the exit code it ended with by itself (None: it
    had to be killed)."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            return proc.wait(timeout=exit_s)
        except subprocess.TimeoutExpired:
            kill_group(proc, exit_s)
            return None
    return proc.returncode


def finish(procs: Sequence[subprocess.Popen], timeout: float) -> list[int]:
    """The exit codes of ``procs``, all awaited within one deadline ``timeout`` [s] from now
    (subprocess.TimeoutExpired when one outlives it); in any case, every group still running
    is killed afterwards (kill_group)."""
    deadline = time.monotonic() + timeout
    try:
        return [p.wait(timeout=max(0.1, deadline - time.monotonic())) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                kill_group(p, 10.0)


def wait_until(done: Callable[[], Any], bound_s: float, spin: Spin | None = None,
               step: float = STEP_S) -> bool:
    """Spin (``spin(timeout)``, else sleep) in steps of at most ``step`` until ``done()`` is
    true, for at most ``bound_s`` [s]; returns whether it is."""
    deadline = time.monotonic() + bound_s
    while not done():
        left = deadline - time.monotonic()
        if left <= 0:
            break
        (spin or time.sleep)(min(step, left))
    return bool(done())


def params_file(folder: str | Path, name: str, values: Mapping[str, Any]) -> str:
    """The parameter file launch_ros writes for ``Node(name=name, parameters=[values])``, as
    ``<folder>/<name>.yaml``; returns its path."""
    path = Path(folder) / f"{name}.yaml"
    path.write_text(yaml.dump({"/**": {"ros__parameters": dict(values)}},
                              default_flow_style=False))
    return str(path)


def node_command(package: str, executable: str, name: str, params: str = "",
                 *ros_args: str) -> list[str]:
    """The command line of ``executable`` of ``package`` (the ament index lookup of ``ros2
    run``, tools/ros2run.py) as node ``name``, with the parameter file ``params`` (if any) and
    further ``ros_args``."""
    from ros2run import find_executable

    cmd = [find_executable(package, executable), "--ros-args", "-r", f"__node:={name}"]
    if params:
        cmd += ["--params-file", params]
    return cmd + list(ros_args)


class Processes:
    """The child processes of one test by name, each in a process group of its own; their output
    lines (stdout and stderr merged) in ``logs[name]``. Every wait is bounded; ``close()`` (also
    on leaving a ``with`` block) kills only the groups started here."""

    def __init__(self, env: Mapping[str, str] | None = None, exit_s: float = EXIT_S):
        """env: entries over os.environ for every child (PYTHONUNBUFFERED=1 always); exit_s:
        the bound of a wait for an exit after a signal [s]."""
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.exit_s = exit_s
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, list[str]] = {}
        self._stamps: dict[str, list[float]] = {}
        self._eof: dict[str, threading.Event] = {}
        self.t0 = time.monotonic()

    def start(self, name: str, cmd: Sequence[str],
              env: Mapping[str, str] | None = None) -> subprocess.Popen:
        """``cmd`` as child ``name`` (env: extra entries for this one)."""
        p = start_in_group(cmd, {**self.env, **(env or {})})
        self.procs[name], self.logs[name], self._stamps[name] = p, [], []
        self._eof[name] = threading.Event()
        threading.Thread(target=self._read, args=(name, p.stdout), daemon=True).start()
        return p

    def _read(self, name: str, stream) -> None:
        for line in stream:
            self._stamps[name].append(time.monotonic() - self.t0)
            self.logs[name].append(line.rstrip("\n"))
        self._eof[name].set()

    def node(self, folder: str | Path, package: str, executable: str, name: str,
             values: Mapping[str, Any], *ros_args: str) -> subprocess.Popen:
        """An installed executable as node ``name`` with ``values`` as launch_ros passes them
        (parameter file in ``folder``)."""
        return self.start(name, node_command(package, executable, name,
                                             params_file(folder, name, values), *ros_args))

    def running(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def ended(self, name: str) -> bool:
        """The output of ``name`` has ended (every line of it is in logs[name])."""
        return self._eof[name].is_set()

    def wait_until(self, done: Callable[[], Any], bound_s: float, spin: Spin | None = None,
                   alive: Iterable[str] = ()) -> bool:
        """wait_until(done, bound_s, spin), given up early when a child named in ``alive``
        has exited; returns whether ``done()`` is true."""
        names = list(alive)
        wait_until(lambda: done() or any(not self.running(n) for n in names), bound_s, spin)
        return bool(done())

    def wait_line(self, name: str, match: str | Callable[[str], bool], bound_s: float,
                  spin: Spin | None = None) -> str:
        """The first output line of ``name`` that contains ``match`` (or for which it is
        true), waited for at most ``bound_s`` [s] and no longer than its output lasts;
        AssertionError (with the report) when none came."""
        hit = match if callable(match) else (lambda ln: match in ln)

        def first() -> str | None:
            return next((ln for ln in list(self.logs[name]) if hit(ln)), None)

        wait_until(lambda: first() is not None or self.ended(name), bound_s, spin)
        line = first()
        if line is None:
            raise AssertionError(f"no line with {match!r} from {name} within {bound_s} s "
                                 f"(exit {self.procs[name].poll()}):\n{self.report()}")
        return line

    def wait_exit(self, name: str, bound_s: float, spin: Spin | None = None) -> int | None:
        """The exit code of ``name``, waited for at most ``bound_s`` [s] (None: still
        running)."""
        p = self.procs[name]
        wait_until(lambda: p.poll() is not None, bound_s, spin)
        return p.poll()

    def wait_output_end(self, bound_s: float, spin: Spin | None = None,
                        names: Iterable[str] | None = None) -> bool:
        """Wait (at most ``bound_s``) until the output of ``names`` (every child) has ended."""
        wanted = list(self.procs if names is None else names)
        return wait_until(lambda: all(self.ended(n) for n in wanted), bound_s, spin)

    def signal(self, name: str, sig: int = signal.SIGINT) -> None:
        """``sig`` to child ``name`` (its PID) when it still runs."""
        if self.running(name):
            self.procs[name].send_signal(sig)

    def interrupt_all(self) -> dict[str, int | None]:
        """SIGINT to every child still running, then each one's exit code, waited for at most
        exit_s each (None: still running)."""
        for name in self.procs:
            self.signal(name)
        codes: dict[str, int | None] = {}
        for name, p in self.procs.items():
            try:
                codes[name] = p.wait(timeout=self.exit_s)
            except subprocess.TimeoutExpired:
                codes[name] = None
        return codes

    def report(self, tail: int = 30) -> str:
        """The last ``tail`` output lines of every child, stamped [s since the start]."""
        return "\n".join(
            # strict=False: the reader thread appends a line's stamp, then the line
            f"--- {n} (exit {p.poll()}):\n" + "\n".join(
                f"{t:7.2f} {ln}"
                for t, ln in list(zip(self._stamps[n], self.logs[n], strict=False))[-tail:])
            for n, p in self.procs.items())

    def close(self) -> None:
        """SIGKILL to every group started here whose child still runs; bounded waits."""
        for p in self.procs.values():
            _sigkill_group(p)
        for p in self.procs.values():
            kill_group(p, self.exit_s)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()


class Probe:
    """A node ``name`` in an rclpy context of its own (on ``domain_id``, else the environment's
    ROS_DOMAIN_ID), not remapped by the process's arguments; ``spin(timeout)`` spins it once.
    ``close()`` (also on leaving a ``with`` block) destroys it and shuts its context down."""

    def __init__(self, name: str, domain_id: int | None = None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        if domain_id is None:
            rclpy.init(context=self.context)
        else:
            rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context, use_global_arguments=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        #: topic -> the samples received (subscriptions made without a callback)
        self.received: dict[str, list] = {}

    def subscribe(self, msg_type: Any, topic: str, callback: Callable | None = None,
                  qos: Any = None):
        """A subscription to ``topic`` (GRAPH_QOS unless ``qos``); without ``callback`` its
        samples go to received[topic]. Returns the subscription."""
        if qos is None:
            from rrr3_common.qos import GRAPH_QOS
            qos = GRAPH_QOS
        if callback is None:
            callback = self.received.setdefault(topic, []).append
        return self.node.create_subscription(msg_type, topic, callback, qos)

    def latest_step(self, msg_type: Any, topic: str) -> Callable[[], int]:
        """A subscription to ``topic`` that keeps only the largest ``step`` of its samples;
        returns the function that tells it (-1 before the first sample)."""
        latest = [-1]

        def on_sample(msg: Any) -> None:
            latest[0] = max(latest[0], msg.step)

        self.subscribe(msg_type, topic, on_sample)
        return lambda: latest[0]

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float, step: float = 0.02) -> None:
        """Spin for ``seconds`` [s wall], never more than ``step`` past it."""
        wait_until(lambda: False, seconds, self.spin, step)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()
