"""The ``cell_processes`` executable: the cell as separate OS processes, without ``launch``.

    ros2 run rrr3_bringup cell_processes --ros-args -p timing:=realtime -p duration:=5.0 \\
        -p mode:=flrac_afc -p scenario:=demo -p output_dir:=results/processes [-r __ns:=/cell2]

Starts the trajectory, the controller, (with ``output_dir`` and ``record``) the recorder, and the
simulator as separate processes, each resolved through the ament index as ``ros2 run`` resolves
it (``<prefix>/lib/<pkg>/<exe>``) and each in a process group of its own, with exactly the
launch file's parameters (rrr3_bringup.graph_parameters.process_parameter_values), given
the way launch_ros gives them (``--ros-args -r __node:=<name> --params-file <file>``, the file
``{'/**': {'ros__parameters': values}}``). A ``-r __ns:=/cell2`` on its own command line is given
to every child (the whole cell moves; its topics are relative).

Sequence: trajectory, controller and recorder first, started at once (their imports, kernel
loading and name checks overlap) and each awaited until it logs ``ready`` (``start_timeout``
from the moment it is awaited), then the simulator (which itself waits for its subscribers:
start_after_clock_subscriber, required_clock_subscribers, required_subscribers). When the
simulator exits, the trajectory and the controller get SIGINT (each waits, bounded, for its
readers' acknowledgements), then the recorder (it drains and finalises the bag). SIGINT or SIGTERM
to ``cell_processes`` is forwarded to every child's process group (to a child still starting once
it is ready: a Python process signalled while it imports dies before its handlers exist; at once
on a second signal or ``start_timeout`` after its start); a child still running ``stop_timeout``
s after its signal is killed (SIGKILL to its group). Every child also gets SIGTERM from the
kernel the moment ``cell_processes`` is gone, however it ended (SIGKILL, the OOM killer:
rrr3_common.parent_watch, the parent-death signal), and stops as after a forwarded signal (the
recorder closes its bag); ``supervise`` therefore runs in the thread that outlives the children
(it stops them all before it returns). Exit code 0 only if every
child exited 0; 1 otherwise (or beyond ``wall_timeout``); 2 for a bad or unknown parameter.
In real time with ``realtime_priority`` > 0 each child, once ready, runs under SCHED_FIFO
(rrr3_bringup.scheduling).

With ``output_dir``: ``params/<node>.yaml`` (the files given), ``logs/<node>.log`` (each child's
output, also printed here prefixed ``[<node>]``), the simulator's ``simulator_summary.json``
(its ``summary_path``) and ``run.json``: each child's exit code, pid, whether it was signalled or
killed, and the simulator's final counters from its summary (or why they are missing); when a bag
was recorded, ``metrics``: the bag's metrics (rrr3_bringup.report.run_metrics, with the divergence
verdict ``diverged``/``diverged_reason``) or ``metrics_error`` saying why there are none
(only for a bag this run's recorder wrote). Written atomically (tmp + rename). An
``output_dir`` that holds a previous run (its run.json, or its bag when this run records) is
refused before anything starts, unless ``overwrite`` (``previous_run``); docs/processes.md
describes it.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import yaml

from rrr3_common.entry_point import EXIT_FAILED, EXIT_OK, run_batch
from rrr3_common.params import load_node_settings
from rrr3_common.parent_watch import ParentDeathSignal
from rrr3_study.scenario import resolve

from .errors import PROJECT_ERRORS, CellError
from .graph_parameters import (
    GRAPH_NODES,
    RECORDER_NODE,
    GraphNode,
    live_view_parameters,
    marker_parameters,
    process_parameter_values,
    scenario_changes,
)
from .scheduling import child_priorities, describe_policy, set_fifo

__all__ = ["SETTINGS", "RUN_FILE", "SUMMARY_FILE", "BAG_DIR", "Child", "find_executable",
           "namespace_of", "child_command", "write_params_file", "previous_run", "supervise",
           "main"]

#: The executable's own parameters (config/cell_processes.yaml).
SETTINGS = load_node_settings("rrr3_bringup", "cell_processes")
RUN_FILE = "run.json"
SUMMARY_FILE = "simulator_summary.json"
#: The bag directory inside output_dir.
BAG_DIR = "bag"
#: The counters run.json copies from the simulator's summary (summary_path), when it has them.
SUMMARY_KEYS = ("steps", "samples", "control_rate_hz", "sim_time", "wall_time",
                "real_time_factor", "missed_commands",
                "deadline_misses", "rejected_commands", "refused_commands", "stale_commands",
                "watchdog_trips", "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "done",
                "error", "session", "intruders")
#: A log line that ends in 'ready' (the executables contract).
READY_LINE = re.compile(r"(^|[\]:]\s*)ready\s*$")
#: Polling period of the supervisor [s wall].
POLL_S = 0.05
SMOKE_DURATION_S = 0.02


def find_executable(package: str, executable: str) -> str:
    """``<prefix>/lib/<package>/<executable>`` from the ament index, as ``ros2 run`` finds it
    (tools/ros2run.py does the same for the shell); CellError when it is not there."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise CellError(f"cell_processes: package {package!r} is not in the ament index "
                        "(build the workspace and source tools/env.sh)") from None
    path = os.path.join(prefix, "lib", package, executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        raise CellError(f"cell_processes: no executable {path}")
    return path


def namespace_of(argv: Sequence[str]) -> str:
    """The namespace remapping (``-r __ns:=/ns`` or ``--remap __ns:=/ns``, also with this node's
    name as prefix) in the ``--ros-args`` part of ``argv``; '' when there is none."""
    ns = ""
    inside = False
    args = list(argv)
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in ("-r", "--remap") and i + 1 < len(args):
            rule = args[i + 1]
            lhs, _, rhs = rule.partition(":=")
            if lhs in ("__ns", "cell_processes:__ns") and rhs:
                ns = rhs if rhs.startswith("/") else "/" + rhs
    return ns


def write_params_file(path: Path, values: Mapping[str, Any]) -> Path:
    """The parameter file launch_ros writes for ``Node(parameters=[values])``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(values)}},
                                   default_flow_style=False))
    return path


def child_command(node: GraphNode, params_file: Path, namespace: str = "") -> list[str]:
    """The command line of one child, as launch_ros's ``Node`` makes it."""
    cmd = [find_executable(node.package, node.executable), "--ros-args", "-r",
           f"__node:={node.name}"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    return cmd + ["--params-file", str(params_file)]


@dataclass
class Child:
    """One child process: its node, Popen, output lines, and how it ended."""

    node: GraphNode
    proc: subprocess.Popen
    log: TextIO | None = None
    ready: threading.Event = field(default_factory=threading.Event)
    eof: threading.Event = field(default_factory=threading.Event)
    lines: list[str] = field(default_factory=list)
    signalled: int | None = None
    killed: bool = False
    signal_time: float = 0.0
    pending: int | None = None
    started: float = field(default_factory=time.monotonic)
    #: the scheduling it got ('SCHED_FIFO 40', 'SCHED_OTHER', or why SCHED_FIFO was refused)
    scheduling: str = ""

    def running(self) -> bool:
        return self.proc.poll() is None

    def signal(self, signum: int) -> None:
        """``signum`` to the child's process group (its own: start_new_session), once."""
        if self.running() and self.signalled is None:
            try:
                os.killpg(self.proc.pid, signum)
            except ProcessLookupError:
                return
            if self.signalled is None:
                self.signalled, self.signal_time = signum, time.monotonic()

    def kill(self) -> None:
        if self.running():
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                return
            self.killed = True

    def record(self) -> dict[str, Any]:
        return {"exit_code": self.proc.returncode, "pid": self.proc.pid,
                "signalled": signal.Signals(self.signalled).name if self.signalled else None,
                "killed": self.killed, "ready": self.ready.is_set(),
                "scheduling": self.scheduling}


def _pump(child: Child, echo: bool) -> None:
    """Read the child's output: prefix and print it, log it, notice 'ready'."""
    assert child.proc.stdout is not None
    for raw in child.proc.stdout:
        line = raw.rstrip("\n")
        child.lines.append(line)
        if len(child.lines) > 200:
            del child.lines[:100]
        if READY_LINE.search(line):
            child.ready.set()
        if echo:
            print(f"[{child.node.name}] {line}", flush=True)
        if child.log is not None:
            child.log.write(line + "\n")
            child.log.flush()
    child.eof.set()


class _Supervisor:
    """Starts, watches and stops the children of one run (see ``supervise``)."""

    def __init__(self, folder: Path, logs: Path | None, namespace: str, env: Mapping[str, str],
                 logger, echo: bool, start_timeout: float, stop_timeout: float,
                 priorities: Mapping[str, int] | None = None):
        self.folder, self.logs, self.namespace, self.env = folder, logs, namespace, dict(env)
        self.priorities = dict(priorities or {})
        self.logger, self.echo = logger, echo
        self.start_timeout, self.stop_timeout = start_timeout, stop_timeout
        self.children: dict[str, Child] = {}
        #: every child gets SIGTERM from the kernel when the thread that started it ends
        #: (rrr3_common.parent_watch): a supervisor killed by SIGKILL leaves no child behind
        self.parent_death = ParentDeathSignal(signal.SIGTERM)
        self.interrupted: int | None = None
        self.signals = 0  # how many SIGINT/SIGTERM came

    def request(self, child: Child, signum: int) -> None:
        """Ask ``child`` to stop with ``signum``: sent now if it is ready, else once it is (a
        Python process signalled while it still imports dies of the default handler, exit -2 /
        -15, before its own handlers exist); sent anyway after ``start_timeout`` from its start
        or on a second SIGINT/SIGTERM to cell_processes."""
        if child.pending is None:
            child.pending = signum
        self.deliver(child)

    def deliver(self, child: Child) -> None:
        """Send a requested signal that is due (see ``request``)."""
        if child.pending is None or child.signalled is not None or not child.running():
            return
        if (child.ready.is_set() or self.signals >= 2
                or time.monotonic() > child.started + self.start_timeout):
            child.signal(child.pending)

    def start(self, node: GraphNode, values: Mapping[str, Any]) -> Child:
        params = write_params_file(self.folder / "params" / f"{node.name}.yaml", values)
        log = None
        if self.logs is not None:
            self.logs.mkdir(parents=True, exist_ok=True)
            path = self.logs / f"{node.name}.log"
            log = open(path, "w", encoding="utf-8")  # noqa: SIM115 - closed with the child
        proc = subprocess.Popen(child_command(node, params, self.namespace), env=self.env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True, preexec_fn=self.parent_death)
        child = self.children[node.name] = Child(node, proc, log)
        child.scheduling = describe_policy(proc.pid)
        threading.Thread(target=_pump, args=(child, self.echo), daemon=True).start()
        self.logger.info(f"started {node.name} (pid {proc.pid})")
        if self.interrupted is not None:  # a signal came while it was being started
            self.request(child, self.interrupted)
        return child

    def forward(self, signum: int, _frame: Any = None) -> None:
        """Signal handler: SIGINT/SIGTERM to every running child's group (``request``)."""
        self.signals += 1
        if self.interrupted is None:
            self.interrupted = signum
        for child in self.children.values():
            self.request(child, signum)

    def await_ready(self, child: Child, timeout: float) -> None:
        """Until the child logged 'ready'; CellError when it exited or ``timeout`` [s] passed."""
        deadline = time.monotonic() + timeout
        while not child.ready.is_set():
            if self.interrupted is not None:
                return
            if not child.running():
                child.eof.wait(timeout=2.0)
                tail = "\n".join(child.lines[-10:])
                raise CellError(f"cell_processes: {child.node.name} exited with "
                                f"{child.proc.returncode} before 'ready':\n{tail}")
            if time.monotonic() > deadline:
                raise CellError(f"cell_processes: {child.node.name} not ready within "
                                f"{timeout:g} s")
            child.ready.wait(timeout=POLL_S)
        self.schedule(child)

    def schedule(self, child: Child) -> None:
        """Once the child is ready: SCHED_FIFO at its priority (``priorities``) for every thread
        it has (its imports, numba caches and DDS start-up ran with normal scheduling); the
        result, or the refusal, in ``child.scheduling``."""
        priority = self.priorities.get(child.node.name, 0)
        if not priority or not child.running():
            return
        refused = set_fifo(child.proc.pid, priority)
        if refused:
            self.logger.warning(f"{child.node.name}: {refused}; normal scheduling")
        child.scheduling = refused or describe_policy(child.proc.pid)

    def stop(self, names: Sequence[str], signum: int = signal.SIGINT) -> None:
        """``signum`` to the named children still running, then wait (bounded) and kill."""
        group = [self.children[n] for n in names if n in self.children]
        for child in group:
            self.request(child, signum)
        for child in group:
            self.wait(child)

    def wait(self, child: Child) -> None:
        """Wait for a child asked to stop (its signal delivered when due, ``request``), SIGKILL
        ``stop_timeout`` after the signal."""
        while child.running():
            if child.pending is None and self.interrupted is not None:
                self.request(child, self.interrupted)
            self.deliver(child)
            left = (child.signal_time or time.monotonic()) + self.stop_timeout - time.monotonic()
            if left <= 0:
                self.logger.warning(f"{child.node.name} still running {self.stop_timeout:g} s "
                                    "after its signal: killed")
                child.kill()
                break
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.proc.wait(timeout=min(POLL_S, left))
        child.proc.wait(timeout=self.stop_timeout)
        child.eof.wait(timeout=2.0)

    def close(self) -> None:
        """Nothing left running (kill what is), output files closed."""
        for child in self.children.values():
            child.kill()
        for child in self.children.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.proc.wait(timeout=self.stop_timeout)
            child.eof.wait(timeout=2.0)
            if child.log is not None:
                child.log.close()


def _order(values: Mapping[str, Any]) -> list[GraphNode]:
    """Start order: trajectory, controller, the recorder (if any), then the simulator."""
    first = [n for n in GRAPH_NODES if n.name != "simulator"]
    if RECORDER_NODE.name in values:
        first.append(RECORDER_NODE)
    return first + [n for n in GRAPH_NODES if n.name == "simulator"]


def _read_summary(path: Path | None) -> tuple:
    """(counters or None, why missing or None) from the simulator's summary file."""
    if path is None:
        return None, "no summary_path given"
    if not path.is_file():
        return None, f"the simulator wrote no summary at {path}"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return None, f"unreadable summary {path}: {exc}"
    return {k: data[k] for k in SUMMARY_KEYS if k in data}, None


def previous_run(folder: Path, record: bool) -> list[str]:
    """What a previous run left in ``folder`` that this run would replace: its ``run.json``
    and, when this run records, its ``bag`` (a killed cell_processes leaves a bag without
    run.json). [] when there is nothing."""
    found = [RUN_FILE] if (folder / RUN_FILE).exists() else []
    if record and (folder / BAG_DIR).exists():
        found.append(BAG_DIR)
    return found


def _clear_previous(folder: Path) -> None:
    """``overwrite``: remove a previous run's files that this run may not rewrite (run.json, the
    simulator's summary, the children's logs and parameter files); its bag is replaced by the
    recorder (``overwrite``)."""
    names = [n.name for n in (*GRAPH_NODES, RECORDER_NODE)]
    for path in (folder / RUN_FILE, folder / SUMMARY_FILE,
                 *(folder / "logs" / f"{n}.log" for n in names),
                 *(folder / "params" / f"{n}.yaml" for n in names)):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _write_json_atomically(path: Path, data: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def supervise(values: Mapping[str, Mapping[str, Any]], folder: Path, *, namespace: str = "",
              logs: Path | None = None, summary_path: Path | None = None,
              run_file: Path | None = None, env: Mapping[str, str] | None = None,
              start_timeout: float = 60.0, wall_timeout: float = 120.0,
              stop_timeout: float = 15.0, handle_signals: bool = True, echo: bool = True,
              logger=None, info: Mapping[str, Any] | None = None,
              early: Sequence[int] = (),
              priorities: Mapping[str, int] | None = None) -> dict[str, Any]:
    """Run the graph of ``values`` (node name -> parameter values, process_parameter_values) as
    separate processes (module docstring); parameter files under ``folder``/params. Returns the
    run record (also written to ``run_file`` when given): ok, children {name: exit_code, pid,
    signalled, killed, ready, scheduling}, simulator (summary counters or None),
    simulator_summary_missing, interrupted (signal name or None), error (str or None), wall_s,
    namespace, info. early: the SIGINT/SIGTERMs noted before (a list the caller's handler appends
    to; read once this function's handlers are in place): with one, nothing is started. priorities:
    node name -> SCHED_FIFO priority of its process (rrr3_bringup.scheduling; absent: normal)."""
    logger = logger or _PrintLogger()
    sup = _Supervisor(folder, logs, namespace, env if env is not None else os.environ, logger,
                      echo, start_timeout, stop_timeout, priorities)
    previous = {}
    if handle_signals:
        previous = {s: signal.signal(s, sup.forward) for s in (signal.SIGINT, signal.SIGTERM)}
    if early:
        sup.interrupted, sup.signals = early[0], len(early)
    error: str | None = None
    t0 = time.monotonic()
    try:
        order = _order(values)
        first = []
        for node in order[:-1]:  # started at once: their imports and name checks overlap
            if sup.interrupted is not None:
                break
            first.append(sup.start(node, values[node.name]))
        for child in first:
            sup.await_ready(child, start_timeout)
        if sup.interrupted is None:
            sim = sup.start(order[-1], values[order[-1].name])
            deadline = t0 + wall_timeout
            scheduled = False
            while sim.running() and sup.interrupted is None:
                if not scheduled and sim.ready.is_set():
                    sup.schedule(sim)  # ready: it holds the start state, the clock not running
                    scheduled = True
                gone = [c for c in sup.children.values() if c is not sim and not c.running()]
                if gone:
                    error = (f"{gone[0].node.name} exited with {gone[0].proc.returncode} "
                             "while the simulator was running")
                    break
                if time.monotonic() > deadline:
                    error = f"not done within {wall_timeout:g} s wall"
                    break
                with contextlib.suppress(subprocess.TimeoutExpired):
                    sim.proc.wait(timeout=POLL_S)
        if sup.interrupted is not None:
            sup.stop(list(sup.children), sup.interrupted)
        else:
            if error is not None:
                sup.stop(["simulator"])
            producers = [n.name for n in GRAPH_NODES if n.name != "simulator"]
            sup.stop(producers)
            sup.stop([RECORDER_NODE.name])
    except CellError as exc:
        error = str(exc)
        sup.stop(list(sup.children), sup.interrupted or signal.SIGINT)
    finally:
        sup.close()
        for s, h in previous.items():
            signal.signal(s, h)
    counters, missing = _read_summary(summary_path)
    children = {name: c.record() for name, c in sup.children.items()}
    complete = set(children) == {n.name for n in _order(values)}
    ok = (error is None and (complete or sup.interrupted is not None)
          and all(c["exit_code"] == 0 and not c["killed"] for c in children.values()))
    record = {"ok": ok, "children": children, "simulator": counters,
              "simulator_summary_missing": missing,
              "interrupted": signal.Signals(sup.interrupted).name if sup.interrupted else None,
              "error": error, "wall_s": round(time.monotonic() - t0, 3), "namespace": namespace,
              "domain_id": (env or os.environ).get("ROS_DOMAIN_ID", ""),
              **({"info": dict(info)} if info else {})}
    if run_file is not None:
        _write_json_atomically(run_file, record)
    return record


class _PrintLogger:
    def info(self, msg: str) -> None:
        print(msg, flush=True)

    warning = error = info


def bag_metrics(bag: str) -> tuple:
    """(metrics, error): the recorded run's metrics (report.run_metrics: the divergence verdict
    among them) or (None, why not) when the bag cannot be read."""
    from .report import open_run, run_metrics  # the bag's analysis (matplotlib): only when recorded

    try:
        return run_metrics(open_run(bag, warn=lambda _msg: None)), None
    except PROJECT_ERRORS as exc:
        return None, str(exc)


def _run(p: Mapping[str, Any], folder: Path, keep: bool, namespace: str, logger,
         smoke: bool = False, early: Sequence[int] = ()) -> int:
    """One run of the parameters ``p`` with its files in ``folder`` (kept: output_dir). smoke:
    run_batch's smoke job (SIGINT ignored, 'ready' logged by run_batch afterwards, so the
    children's output, their own 'ready' lines among it, is not echoed); early: the
    signals that came before the supervisor took over (then nothing is started)."""
    scenario = resolve(p["scenario"], **scenario_changes(
        p["mode"], p["disturbance"], p["duration"] if p["duration"] > 0 else None))
    record = keep and bool(p["record"])
    bag = str(folder / BAG_DIR) if record else ""
    summary = folder / SUMMARY_FILE
    values = process_parameter_values(scenario, p["timing"], bag=bag,
                                      overwrite=bool(p["overwrite"]), summary_path=str(summary),
                                      simulator={**live_view_parameters(p),
                                                 **marker_parameters(p)},
                                      control_rate_hz=p["control_rate_hz"])
    if keep:  # nothing is started, and nothing written, over a previous run's results
        found = previous_run(folder, record)
        if found and not p["overwrite"]:
            raise CellError(f"cell_processes: {folder} holds a previous run's "
                            f"{' and '.join(found)}; not overwriting it (-p overwrite:=true "
                            "replaces it, or give another output_dir); nothing started")
        _clear_previous(folder)
    elif summary.exists():
        summary.unlink()
    wall = p["wall_timeout"] or 60.0 + 30.0 * scenario.duration
    info = {"scenario": scenario.name, "mode": scenario.mode, "timing": p["timing"],
            "duration_s": scenario.duration, "bag": bag or None,
            "control_rate_hz": p["control_rate_hz"] or 1.0 / scenario.dt}
    logger.info(f"cell_processes: scenario {scenario.name!r}, mode {scenario.mode}, "
                f"{scenario.duration} s, timing {p['timing']}"
                + (f", control rate {p['control_rate_hz']:g} Hz" if p["control_rate_hz"] else "")
                + (f", namespace {namespace}" if namespace else "")
                + (f", bag {bag}" if bag else "") + f", files in {folder}")
    if not smoke:
        logger.info("ready")
    result = supervise(values, folder, namespace=namespace, logs=folder / "logs",
                       summary_path=summary, run_file=folder / RUN_FILE if keep else None,
                       start_timeout=p["start_timeout"], wall_timeout=wall,
                       stop_timeout=p["stop_timeout"], handle_signals=not smoke, echo=not smoke,
                       logger=logger, info=info, early=early,
                       priorities=child_priorities(p["realtime_priority"], values)
                       if p["timing"] == "realtime" else None)
    recorded = result["children"].get(RECORDER_NODE.name, {}).get("ready", False)
    if keep and bag and recorded and Path(bag, "metadata.yaml").is_file():  # this run's bag only
        result["metrics"], result["metrics_error"] = bag_metrics(bag)
        _write_json_atomically(folder / RUN_FILE, result)
        if result["metrics"] is not None and result["metrics"]["diverged"]:
            logger.warning(f"cell_processes: the run diverged: "
                           f"{result['metrics']['diverged_reason']}")
    codes = {n: c["exit_code"] for n, c in result["children"].items()}
    counters = result["simulator"] or {}
    logger.info(f"cell_processes: exit codes {codes}; simulator "
                + (", ".join(f"{k} {counters[k]}" for k in ("steps", "real_time_factor",
                                                             "missed_commands", "deadline_misses")
                             if k in counters) or f"summary missing: "
                   f"{result['simulator_summary_missing']}")
                + (f"; error: {result['error']}" if result["error"] else ""))
    if not result["ok"]:
        if result["error"]:
            logger.error(f"cell_processes: {result['error']}")
        return EXIT_FAILED
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point (module docstring); returns the exit code."""
    argv = list(sys.argv if argv is None else argv)
    namespace = namespace_of(argv)
    # From the start, a SIGINT/SIGTERM is noted (not a KeyboardInterrupt somewhere in the set-up,
    # nor SIGTERM's default death with children running): the supervisor acts on it.
    early: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _frame: early.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}

    def job(p: dict[str, Any], _own: list[str], logger) -> int:
        try:
            if p["output_dir"]:
                folder = Path(p["output_dir"]).absolute()
                folder.mkdir(parents=True, exist_ok=True)
                return _run(p, folder, True, namespace, logger, early=early)
            with tempfile.TemporaryDirectory(prefix="rrr3_cell_processes_") as tmp:
                return _run(p, Path(tmp), False, namespace, logger, early=early)
        except (*PROJECT_ERRORS, OSError, ValueError) as exc:
            logger.error(f"cell_processes: {exc}")
            return EXIT_FAILED

    def smoke(folder: str, logger) -> str:
        p = {**SETTINGS.defaults, "duration": SMOKE_DURATION_S, "output_dir": folder,
             "record": False}
        rc = _run(p, Path(folder), True, "", logger, smoke=True)
        run = json.loads((Path(folder) / RUN_FILE).read_text())
        if rc != EXIT_OK:
            raise CellError(f"the smoke run failed: {run['error'] or run['children']}")
        return f"three processes, exit codes {[c['exit_code'] for c in run['children'].values()]}"

    try:
        return run_batch("cell_processes", SETTINGS, argv, job, smoke_job=smoke,
                         job_errors=(*PROJECT_ERRORS, OSError))
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
