#!/usr/bin/env python3
"""Benchmark: the realtime cell as three separate processes at 1 kHz (simulator).

The installed executables (``make build``) simulator (``timing:=realtime``), trajectory and
controller (default ``flrac_afc``) run as separate OS processes, each in its own process group,
with the launch file's parameters (rrr3_bringup.cell.launch_parameter_values), no recorder, in a
DDS domain of their own. The simulator holds the start state until the controller answered
sample 0, runs ``--seconds`` of simulation time and writes its summary JSON (summary_path); the
numbers come from that summary (missed commands, deadline misses, step lateness p50/p99/max,
real-time factor, watchdog trips) and the CPU time each process used (os.wait4 / /proc).

Run alone (not under pytest; the machine should be quiet):

    python bench/bench_realtime_processes.py [--seconds 10] [--mode flrac_afc] [--repeat 1]
        [--taskset]   # pin simulator and controller to a core each, trajectory with the simulator
        [--set simulator.clock_decimation=10 ...]   # extra node parameters (the knobs)
        [--partner echo]   # a minimal answering process instead of trajectory + controller
        [--no-loop-profile]   # the nodes without RRR3_LOOP_PROFILE=1 (rrr3_common.loop_profile)
        [--fifo simulator --fifo controller ...]   # SCHED_FIFO from each node's start
        [--tree DIR --tree .]   # the graphs of other trees (built), runs alternating
        [--record both]   # with the recorder (its bag in the run's folder), without, or both
        [--count-deliveries]   # runs of their own with the delivery counter beside the graph

Merges keys into results/bench/bench.json: realtime_processes_missed_fraction,
realtime_processes_rtf, realtime_processes_lateness_p50_ms, _p99_ms, _max_ms,
realtime_processes_deadline_misses, realtime_processes_watchdog_trips,
realtime_processes_cpu_s (per process, start-up included), realtime_processes_cpu_per_s_running
(per process: CPU seconds per second of the running clock, start-up excluded) and
realtime_processes_meta (load average before and after, seconds, mode, repeat), and
realtime_processes_per_period: per process and per control period (the simulator's steps), the CPU
[us] of the running clock and, from each node's own-loop profile (RRR3_LOOP_PROFILE=1, on unless
--no-loop-profile: rrr3_common.loop_profile), the deliveries made and received and the time [us] in
take, compute, publish and serve (the executor's turns). Target (quiet 2-core
machine): missed < 0.1 %, RTF 1.00 +/- 0.01, p99 lateness < 0.5 ms. With --repeat N the worst run of
N is reported (and every run in _runs). With --partner echo the keys are realtime_processes_echo_*
(the simulator's own share).

Before and after (docs/processes.md, "Where the time goes: before and after"): ``--tree DIR``
(repeatable) runs the graph of the tree DIR, its installed executables and launch parameters in
its own environment (its tools/env.sh, sourced from a clean one), so a tree without the loop
profile can be measured beside this one; the runs alternate between the trees (and, with
``--record both``, between without and with the recorder) so that a drift of the machine's load
meets each. What is measured from outside is the same for every tree: the CPU of each process
per control period (/proc), the simulator's summary (missed fraction, RTF, lateness) and, with
``--count-deliveries``, the messages published and the deliveries made and received per control
period, per topic and per node, from a listener (DELIVERY_COUNTER: the writers' publication
sequence numbers, the graph's readers). The listener is one more reader of every topic, so it
runs in runs of its own, one per tree and recorder setting after the timed ones; the take,
compute, publish and serve times come from the loop profile where a tree has one. The key is
then realtime_processes_trees (per configuration: each run's missed fraction, RTF, p99
lateness, and per process the medians; every run), and the two tables are printed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from bench_results import merge_bench_keys  # noqa: E402  (tools/ is not a package)
from ros2run import find_executable  # noqa: E402

from rrr3_bringup.scheduling import child_priorities, set_fifo  # noqa: E402
from rrr3_common.loop_profile import ENV as PROFILE_ENV  # noqa: E402
from rrr3_common.loop_profile import per_period  # noqa: E402

#: (package, executable, node name), in start order: the simulator last
NODES = (("rrr3_control", "trajectory", "trajectory"), ("rrr3_control", "controller", "controller"),
         ("rrr3_sim", "simulator", "simulator"))
#: --partner echo: a minimal answering process instead of trajectory + controller (the
#: simulator's own share of the budget: a reply costs one take and one publish, on its own wait
#: set as the controller's own_loop)
ECHO = r"""
import time
import rclpy
from rclpy.executors import ExternalShutdownException
from rrr3_common.own_loop import OwnLoop
from rrr3_common.qos import GRAPH_QOS, STREAM_LATE_JOINER_QOS
from rrr3_msgs.msg import ActuatorState, TorqueCommand
rclpy.init()
node = rclpy.create_node("controller")
pub = node.create_publisher(TorqueCommand, "actuators/command", STREAM_LATE_JOINER_QOS)
cmd = TorqueCommand(effort=[0.0, 0.0, 0.0])
def on_state(msg):
    cmd.header.stamp, cmd.step, cmd.session = msg.header.stamp, msg.step, msg.session
    pub.publish(cmd)
sub = node.create_subscription(ActuatorState, "actuators/state", on_state, GRAPH_QOS)
loop = OwnLoop(node, [(sub, on_state, False)])  # its own wait set, as the controller's own_loop
try:
    while rclpy.ok():
        loop.wait(0.5)
        loop.take()
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""
#: --tree: run in another tree's environment (tools/env.sh), it prints that tree's launch
#: parameters and its executables' paths as JSON (argv: seconds, mode, bag or '')
TREE_PROBE = r"""
import json, sys
sys.path.insert(0, "tools")
from ros2run import find_executable
from rrr3_bringup.cell import launch_parameter_values
from rrr3_bringup.graph_parameters import GRAPH_NODES, RECORDER_NODE
seconds, mode, bag = sys.argv[1:4]
values = launch_parameter_values(duration=seconds, timing="realtime", mode=mode, bag=bag)
nodes = [n for n in GRAPH_NODES if n.name != "simulator"]
nodes += [RECORDER_NODE] if bag else []
nodes += [n for n in GRAPH_NODES if n.name == "simulator"]
print(json.dumps({"values": values, "python": sys.executable,
                  "nodes": [[n.name, find_executable(n.package, n.executable)] for n in nodes]}))
"""
#: --count-deliveries: a listener on every topic of the graph (best effort, depth 1, raw: it
#: deserialises nothing and may miss messages) that reads each message's publication sequence
#: number (the writer's count of messages published); SIGUSR1 marks the counts (and the graph:
#: who publishes and who reads each topic), SIGINT writes the marks to argv[1] as JSON and ends.
#: The same script for every tree (it imports only rclpy and the message types it meets).
DELIVERY_COUNTER = r"""
import importlib, json, signal, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
def get_message(name):  # 'pkg/msg/Type' -> the class
    pkg, kind, cls = name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), cls)
NAME = "delivery_counter"
rclpy.init()
node = rclpy.create_node(NAME)
qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
subs, seen, marks, flags = {}, {}, [], {"marks": 0, "stop": False}
signal.signal(signal.SIGUSR1, lambda *_: flags.__setitem__("marks", flags["marks"] + 1))
signal.signal(signal.SIGINT, lambda *_: flags.__setitem__("stop", True))
signal.signal(signal.SIGTERM, lambda *_: flags.__setitem__("stop", True))

def discover():
    for topic, types in node.get_topic_names_and_types():
        if topic in subs:
            continue
        try:
            subs[topic] = node.create_subscription(get_message(types[0]), topic, lambda m: None,
                                                   qos, raw=True)
        except Exception:  # a type this environment cannot import: not counted
            subs[topic] = None
        seen[topic] = {"seq": None, "taken": 0}

def take_all():
    for topic, sub in subs.items():
        while sub is not None:
            with sub.handle:
                got = sub.handle.take_message(sub.msg_type, True)
            if got is None:
                break
            st = seen[topic]
            st["taken"] += 1
            seq = got[1].get("publication_sequence_number")
            if isinstance(seq, int) and 0 < seq < 2 ** 62:
                st["seq"] = max(seq, st["seq"] or 0)

def graph():
    out = {}
    for topic in subs:
        pubs = [i.node_name for i in node.get_publishers_info_by_topic(topic)
                if i.node_name != NAME]
        reads = [i.node_name for i in node.get_subscriptions_info_by_topic(topic)
                 if i.node_name != NAME]
        out[topic] = {"publishers": pubs, "readers": reads}
    return out

widest = {}  # per topic, the graph seen with the most endpoints (a writer that ended is kept)

def merged():
    for topic, g in graph().items():
        old = widest.get(topic, {"publishers": [], "readers": []})
        if len(g["publishers"]) + len(g["readers"]) >= len(old["publishers"]) + len(old["readers"]):
            widest[topic] = g
    return json.loads(json.dumps(widest))

last = 0.0
while not flags["stop"]:
    if time.monotonic() - last > 0.5:
        discover()
        merged()
        last = time.monotonic()
    take_all()
    while len(marks) < flags["marks"]:
        discover()
        take_all()
        marks.append({"t": time.monotonic(), "topics": json.loads(json.dumps(seen)),
                      "graph": merged()})
    time.sleep(0.1)  # a few takes a second: the sequence numbers need no more
while len(marks) < flags["marks"]:  # one asked for just before the stop
    take_all()
    marks.append({"t": time.monotonic(), "topics": json.loads(json.dumps(seen)),
                  "graph": merged()})
with open(sys.argv[1], "w") as f:
    json.dump({"marks": marks}, f)
"""
#: --fifo: the cell's realtime_priority (rrr3_bringup.scheduling: simulator and controller at it,
#: the trajectory one below, as cell_processes -p realtime_priority:=40)
REALTIME_PRIORITY = 40
#: with --fifo, this process's watch loop (it polls every 50 ms) and the delivery counter run
#: one above the graph: a graph that takes both cores would otherwise make them read late
WATCH_PRIORITY = REALTIME_PRIORITY + 1
START_S = 60.0     # bound on start-up (numba caches, discovery) on top of the run
EXIT_S = 10.0      # bound on each exit after SIGINT
RECORDER_EXIT_S = 60.0  # the recorder's: it writes its queues and closes its bag


def _cpu_s(pid: int) -> float:
    """User + system CPU time [s] of a running process (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _parse_sets(sets) -> dict:
    """['simulator.clock_decimation=10', ...] -> {'simulator': {'clock_decimation': 10}} (YAML
    values)."""
    out: dict = {}
    for item in sets or ():
        key, _, text = item.partition("=")
        node, _, name = key.partition(".")
        if not name or node not in {n for _, _, n in NODES}:
            raise SystemExit(f"--set {item!r}: expected "
                             "<simulator|trajectory|controller>.<name>=<value>")
        out.setdefault(node, {})[name] = yaml.safe_load(text)
    return out


def _logged_profile(log: Path) -> dict | None:
    """The totals a node logged at exit (``loop profile: {json}``, rrr3_common.own_loop), or
    None."""
    marker = "loop profile: "
    for line in reversed(log.read_text(errors="replace").splitlines()):
        if marker in line:
            return json.loads(line.split(marker, 1)[1])
    return None


def _per_period(r: dict) -> dict:
    """Per process, per control period (the run's simulator steps): cpu_us (running clock) and
    the loop profile's deliveries and section times [us] (``per_period``)."""
    steps = max(1, int(r["steps"]))
    out: dict = {}
    for name, cpu in r["cpu_running_s"].items():
        row = {"cpu_us": cpu * 1e6 / steps}
        totals = r["loop_profiles"].get(name)
        if totals is not None:
            row.update(per_period(totals, steps))
        counted = r.get("counted", {}).get("per_node", {}).get(name)
        if counted is not None:  # the delivery counter's (the same for every tree)
            row.update({f"counted_{k}": v for k, v in counted.items()})
        out[name] = {k: round(v, 3) for k, v in row.items()}
    return out


def _median(xs):
    xs = sorted(x for x in xs if x is not None)
    if not xs:
        return None
    mid = len(xs) // 2
    return xs[mid] if len(xs) % 2 else 0.5 * (xs[mid - 1] + xs[mid])


#: the processes' order in the table
ORDER = ("simulator", "controller", "trajectory", "recorder", "counter")
#: per process, in the before/after table: (key in per_period, column title)
TABLE_COLUMNS = (("cpu_us", "CPU [us]"), ("counted_published", "published"),
                 ("counted_deliveries_made", "deliveries made"),
                 ("counted_deliveries_received", "deliveries received"),
                 ("take_us", "take [us]"), ("compute_us", "compute [us]"),
                 ("publish_us", "publish [us]"), ("serve_us", "serve [us]"))


def compare(runs: list) -> dict:
    """Per (tree, recorder): the missed fraction, RTF and p99 lateness of each run without the
    delivery counter and, per process and per control period, the median over those runs of
    each TABLE_COLUMNS value (None where a tree has no loop profile), the counted_* ones from
    the runs with the counter (``counted``: published messages and deliveries per topic)."""
    groups: dict = {}
    for r in runs:
        groups.setdefault((r["tree"], r["record"]), []).append(r)
    out = {}
    for (tree, record), rs in groups.items():
        timed = [r for r in rs if "counted" not in r] or rs
        counted = [r for r in rs if "counted" in r]
        names = sorted({n for r in timed for n in r["per_period"]},
                       key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER))

        def value(name, key, timed=timed, counted=counted):
            source = counted if key.startswith("counted_") else timed
            return _median([r["per_period"].get(name, {}).get(key) for r in source])
        out[f"{tree} recorder={'yes' if record else 'no'}"] = {
            "steps": [r["steps"] for r in timed],
            "error": [r.get("error") or "" for r in timed],
            "missed_fraction": [round(r["missed_fraction"], 4) for r in timed],
            "rtf": [round(r["real_time_factor"], 4) for r in timed],
            "lateness_p99_ms": [r["lateness_p99_ms"] for r in timed],
            "counted_run_missed_fraction": [round(r["missed_fraction"], 4) for r in counted],
            "deliveries_per_step": _median([r["counted"]["total_per_step"] for r in counted]),
            "topics_per_step": {t: {"per_step": v["per_step"], "readers": v["readers"]}
                                for r in counted[:1] for t, v in r["counted"]["topics"].items()},
            "per_process": {n: {k: value(n, k) for k, _ in TABLE_COLUMNS} for n in names}}
    return out


def table(summary: dict) -> str:
    """The compare() summary as two markdown tables: per configuration (missed fraction, RTF
    and p99 lateness of each run, deliveries per step) and per configuration and process."""
    def cell(v):
        return "-" if v is None else (f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}")

    def runs(xs, fmt):
        return ", ".join("-" if x is None else fmt.format(x) for x in xs)
    rows = ["| configuration | steps | missed | RTF | p99 lateness [ms] | deliveries per step |",
            "|---|---|---|---|---|---|"]
    for config, g in summary.items():
        rows.append(f"| {config} | {runs(g['steps'], '{}')} "
                    f"| {runs([100 * m for m in g['missed_fraction']], '{:.1f} %')} "
                    f"| {runs(g['rtf'], '{:.3f}')} | {runs(g['lateness_p99_ms'], '{:.1f}')} "
                    f"| {cell(g['deliveries_per_step'])} |")
    head = ["configuration", "process"] + [t for _, t in TABLE_COLUMNS]
    rows += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for config, g in summary.items():
        for i, (name, row) in enumerate(g["per_process"].items()):
            rows.append("| " + " | ".join([config if i == 0 else "", name]
                                          + [cell(row[k]) for k, _ in TABLE_COLUMNS]) + " |")
    return "\n".join(rows)


#: variables a tree's environment starts from (tools/env.sh and the workspace's setup.bash add
#: the rest: the venv, AMENT_PREFIX_PATH, PYTHONPATH, the message libraries)
PASS_ENV = ("HOME", "PATH", "LANG", "LC_ALL", "TERM", "TMPDIR", "USER", "RRR3_VENV",
            "RMW_IMPLEMENTATION", "ROS_LOG_DIR", "NUMBA_CACHE_DIR")


class Tree:
    """Another tree's graph (--tree): its environment (its tools/env.sh, sourced from a clean
    environment), launch parameters and installed executables, asked of that tree itself."""

    def __init__(self, root: Path):
        self.root = root.resolve()
        self.label = self._label()
        clean = {k: os.environ[k] for k in PASS_ENV if k in os.environ}
        got = subprocess.run(
            ["bash", "-c", '. tools/env.sh >/dev/null && exec python -c '
             '"import json, os; print(json.dumps(dict(os.environ)))"'],
            cwd=self.root, env=clean, capture_output=True, text=True, timeout=120, check=False)
        if got.returncode != 0:
            raise SystemExit(f"--tree {root}: tools/env.sh failed: {got.stderr.strip()}")
        self.env = json.loads(got.stdout)
        self.python = os.path.join(self.env["VIRTUAL_ENV"], "bin", "python")

    def _label(self) -> str:
        got = subprocess.run(["git", "-C", str(self.root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=False)
        return f"{self.root.name}@{got.stdout.strip() or '?'}"

    def graph(self, seconds: float, mode: str, bag: str) -> tuple[dict, list]:
        """(parameter values per node, [(node name, executable path)] in start order)."""
        got = subprocess.run([self.python, "-c", TREE_PROBE, str(seconds), mode, bag],
                             cwd=self.root, env=self.env, capture_output=True, text=True,
                             timeout=120, check=False)
        if got.returncode != 0:
            raise SystemExit(f"--tree {self.root}: its launch parameters: {got.stderr.strip()}")
        data = json.loads(got.stdout)
        return data["values"], [tuple(n) for n in data["nodes"]]


def _own_graph(seconds: float, mode: str, bag: str) -> tuple[dict, list]:
    """This tree's (parameter values, [(node name, executable)]), as Tree.graph."""
    from rrr3_bringup.cell import launch_parameter_values
    from rrr3_bringup.graph_parameters import RECORDER_NODE

    values = launch_parameter_values(duration=str(seconds), timing="realtime", mode=mode, bag=bag)
    nodes = [(name, find_executable(pkg, exe)) for pkg, exe, name in NODES[:-1]]
    if bag:
        nodes.append((RECORDER_NODE.name,
                      find_executable(RECORDER_NODE.package, RECORDER_NODE.executable)))
    pkg, exe, name = NODES[-1]
    return values, nodes + [(name, find_executable(pkg, exe))]


#: the simulator's sample to the controller: one a control period in every tree
SAMPLE_TOPIC = "/actuators/state"


def _counted_deliveries(marks: list, steps: int) -> dict:
    """From the delivery counter's two marks (clock start, simulator's exit), per control
    period (the SAMPLE_TOPIC messages between the marks; steps if there are none): per topic the
    messages published (the writer's sequence numbers; where a topic has several writers, the
    messages the counter took: a lower bound, ``method`` says which) and its readers (the
    counter not among them); per node the deliveries made (published x readers in other nodes,
    shared among a topic's writers) and received. The graph is the widest the counter saw (a
    writer that ended before the last mark is kept); a topic it met after the first mark counts
    from its writer's start."""
    first, last = marks[0], marks[-1]
    # the control periods between the marks: the simulator's samples (one a period)
    a, b = (m["topics"].get(SAMPLE_TOPIC, {}).get("seq") for m in (first, last))
    n = b - a if a and b and b > a else max(1, steps)
    topics: dict = {}
    made: dict = {}
    received: dict = {}
    published: dict = {}
    for topic, g in last["graph"].items():
        a = first["topics"].get(topic) or {"seq": None, "taken": 0}
        b = last["topics"].get(topic) or a
        writers = g["publishers"]
        if len(set(writers)) == 1 and len(writers) == 1 and b["seq"] is not None:
            count, method = b["seq"] - (a["seq"] or 0), "seq"
        else:
            count, method = b["taken"] - a["taken"], "taken"
        if count <= 0:
            continue
        per = count / n
        topics[topic] = {"per_step": round(per, 4), "writers": writers,
                         "readers": g["readers"], "method": method}
        for w in writers:
            share = per / len(writers)
            published[w] = published.get(w, 0.0) + share
            made[w] = made.get(w, 0.0) + share * sum(1 for r in g["readers"] if r != w)
        for r in g["readers"]:
            if r not in writers:
                received[r] = received.get(r, 0.0) + per
    per_node = {name: {"deliveries_made": round(made.get(name, 0.0), 3),
                       "deliveries_received": round(received.get(name, 0.0), 3),
                       "published": round(published.get(name, 0.0), 3)}
                for name in sorted(set(made) | set(received) | set(published))}
    return {"topics": topics, "per_node": per_node, "periods": n,
            "total_per_step": round(sum(made.values()), 3)}


def run_once(seconds: float, mode: str, taskset: bool, folder: Path, sets=None,
             partner: str = "cell", profile=(), fifo=(), loop_profile: bool = True,
             tree: Tree | None = None, record: bool = False, count: bool = False) -> dict:
    """One realtime run of ``seconds`` (three processes, four with ``record``: the recorder,
    its bag in ``folder``); the simulator's summary plus cpu_s and the exit codes. sets: extra
    parameters per node ({'simulator': {name: value}}); profile: node names run under cProfile
    (``<folder>/<name>.prof``; slower, for where the time goes); tree: run that tree's graph in
    its environment (None: this one's); count: run the delivery counter beside it
    (``counted``). Raises RuntimeError when the run did not end within its bounds."""
    bag = str(folder / "bag") if record else ""
    values, nodes = tree.graph(seconds, mode, bag) if tree else _own_graph(seconds, mode, bag)
    python = tree.python if tree else sys.executable
    for node, extra in (sets or {}).items():
        values[node].update(extra)
    summary_path = folder / "summary.json"
    values["simulator"]["summary_path"] = str(summary_path)
    # the domain rrr3_bringup.isolation holds for this process (python -m rrr3_bringup.isolation)
    domain = os.environ.get("ROS_DOMAIN_ID") or str(1 + (os.getpid() + 17) % 100)
    env = {**(tree.env if tree else os.environ), "ROS_DOMAIN_ID": domain,
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONUNBUFFERED": "1",
           "RCUTILS_COLORIZED_OUTPUT": "0"}
    env.pop(PROFILE_ENV, None)
    if loop_profile:
        env[PROFILE_ENV] = "1"
    cores = {"simulator": "0", "trajectory": "0", "controller": "1", "recorder": "0"}
    procs, logs, cpu = {}, {}, {}
    counter = None
    try:
        if partner == "echo":  # no trajectory: the path's start velocity would coast away
            values["simulator"]["initial_velocity"] = [0.0, 0.0, 0.0]
            values["simulator"]["start_after_clock_subscriber"] = False
            values["simulator"]["required_clock_subscribers"] = []
            values["simulator"]["disturbance.model"] = "none"  # zero torque: it must stay put
            values["simulator"]["disturbance.spec"] = ""
        if count:  # before the graph: it subscribes to each topic as the topic appears
            (folder / "counter.py").write_text(DELIVERY_COUNTER)
            logs["counter"] = open(folder / "counter.log", "w")  # noqa: SIM115 - closed below
            counter = subprocess.Popen([python, str(folder / "counter.py"),
                                        str(folder / "counted.json")], stdout=logs["counter"],
                                       stderr=subprocess.STDOUT, env=env, start_new_session=True)
            if fifo:  # above the graph: its marks are not late (its runs are not timed)
                refused = set_fifo(counter.pid, WATCH_PRIORITY)
                if refused:
                    raise RuntimeError(f"delivery counter: {refused}")
        for name, exe in nodes:
            if partner == "echo" and name == "trajectory":
                continue
            pfile = folder / f"{name}.yaml"
            pfile.write_text(yaml.dump({"/**": {"ros__parameters": values[name]}}))
            cmd = [exe, "--ros-args", "-r", f"__node:={name}", "--params-file", str(pfile)]
            if partner == "echo" and name == "controller":
                (folder / "echo.py").write_text(ECHO)
                cmd = [python, str(folder / "echo.py")]
            if name in profile:
                cmd = [python, "-m", "cProfile", "-o", str(folder / f"{name}.prof")] + cmd
            if taskset:
                cmd = ["taskset", "-c", cores[name]] + cmd
            logs[name] = open(folder / f"{name}.log", "w")  # noqa: SIM115 - closed with the child
            procs[name] = subprocess.Popen(cmd, stdout=logs[name], stderr=subprocess.STDOUT,
                                           env=env, start_new_session=True)
            if name in fifo:  # from its start, the whole process (its DDS threads inherit it)
                prio = child_priorities(REALTIME_PRIORITY, [name]).get(name, REALTIME_PRIORITY)
                refused = set_fifo(procs[name].pid, prio)
                if refused:
                    raise RuntimeError(f"{name}: {refused}")
        sim = procs["simulator"]
        if fifo:  # this loop reads the CPU times when the clock starts: not late behind the graph
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WATCH_PRIORITY))
        deadline = time.monotonic() + START_S + 2.0 * seconds
        cpu0: dict = {}  # CPU [s] of each process when the clock started (start-up excluded)
        while time.monotonic() < deadline:
            if not cpu0 and "clock running" in (folder / "simulator.log").read_text():
                cpu0 = {n: _cpu_s(p.pid) for n, p in procs.items() if p.poll() is None}
                t_clock = time.monotonic()
                if counter is not None:
                    cpu0["counter"] = _cpu_s(counter.pid)
                    counter.send_signal(signal.SIGUSR1)
            pid, status, usage = os.wait4(sim.pid, os.WNOHANG)
            if pid:
                sim.returncode = os.waitstatus_to_exitcode(status)
                cpu["simulator"] = usage.ru_utime + usage.ru_stime
                break
            time.sleep(0.05)
        else:
            raise RuntimeError(f"the simulator did not end within {START_S + 2 * seconds:.0f} s; "
                               f"logs in {folder}")
        if counter is not None:
            counter.send_signal(signal.SIGUSR1)
        others = [n for n, _ in nodes if n in procs and n != "simulator"]
        for name in others:
            if procs[name].poll() is None:
                cpu[name] = _cpu_s(procs[name].pid)
        if counter is not None and counter.poll() is None:
            time.sleep(0.5)  # its second mark
            cpu["counter"] = _cpu_s(counter.pid)
            counter.send_signal(signal.SIGINT)
        for name in others:
            if procs[name].poll() is None:
                procs[name].send_signal(signal.SIGINT)
        codes: dict[str, int | None] = {"simulator": sim.returncode}
        waited = {n: procs[n] for n in others}
        if counter is not None:
            waited["counter"] = counter
        for name, proc in waited.items():
            try:
                codes[name] = proc.wait(timeout=RECORDER_EXIT_S if name == "recorder" else EXIT_S)
            except subprocess.TimeoutExpired:
                codes[name] = None
        summary = json.loads(summary_path.read_text())
        run_wall = time.monotonic() - t_clock if cpu0 else float("nan")
        # CPU per second of the running clock (after start-up: imports, discovery, name checks)
        cpu_running = {n: cpu[n] - cpu0[n] for n in cpu0 if n in cpu}
        cpu_rate = {n: round(c / run_wall, 3) for n, c in cpu_running.items()}
        profiles = {"simulator": summary.pop("loop_profile", None)}
        for name in others:
            profiles[name] = _logged_profile(folder / f"{name}.log")
        out = {**summary, "cpu_s": cpu, "cpu_running_s": cpu_running,
               "cpu_per_s_running": cpu_rate, "exit_codes": codes,
               "loop_profiles": {n: p for n, p in profiles.items() if p is not None},
               "tree": tree.label if tree else "this tree", "record": record}
        counted = folder / "counted.json"
        if counter is not None and counted.exists():
            marks = json.loads(counted.read_text())["marks"]
            if len(marks) >= 2:
                out["counted"] = _counted_deliveries(marks, int(summary["steps"]))
        return out
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        for p in [*procs.values(), *([counter] if counter is not None else [])]:
            if p.poll() is None:  # only the process groups this run made
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=EXIT_S)
        for f in logs.values():
            f.close()


def _run(a, i: int, tree: Tree | None, record: bool, count: bool) -> dict:
    """Run i of the command line ``a`` for tree and record, with the delivery counter or
    without; the run with per_period and missed_fraction, printed."""
    with tempfile.TemporaryDirectory(prefix="rrr3_rt_bench_") as tmp:
        tag = (f"run{i}" + (f"_{tree.root.name}" if tree else "") + ("_rec" if record else "")
               + ("_counted" if count else ""))
        folder = Path(a.keep) / tag if a.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        r = run_once(a.seconds, a.mode, a.taskset, folder, _parse_sets(a.set), a.partner,
                     a.profile, a.fifo, not a.no_loop_profile, tree, record, count)
    r["per_period"] = _per_period(r)
    steps = max(1, r["steps"])
    r["missed_fraction"] = r["missed_commands"] / steps
    print(json.dumps({k: r.get(k) for k in ("tree", "record", "steps", "real_time_factor",
                                            "missed_commands", "missed_fraction",
                                            "deadline_misses", "lateness_p50_ms",
                                            "lateness_p99_ms", "lateness_max_ms", "watchdog_trips",
                                            "stale_commands", "refused_commands", "cpu_s",
                                            "cpu_per_s_running", "per_period",
                                            "exit_codes", "error")}), flush=True)
    return r


def main(argv=None) -> int:
    """Run and measure (module docstring), merge the keys into results/bench/bench.json."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="simulated (= wall) seconds per run")
    ap.add_argument("--mode", default="flrac_afc")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--taskset", action="store_true", help="pin the processes to cores")
    ap.add_argument("--partner", choices=("cell", "echo"), default="cell",
                    help="cell: trajectory + controller; echo: a minimal answering process "
                         "(the simulator's own share)")
    ap.add_argument("--set", action="append", metavar="NODE.NAME=VALUE",
                    help="an extra node parameter, e.g. simulator.clock_decimation=10 (repeatable)")
    ap.add_argument("--keep", help="keep logs and summaries in this folder")
    ap.add_argument("--fifo", action="append", default=[], metavar="NODE",
                    help=f"run NODE under SCHED_FIFO (realtime_priority {REALTIME_PRIORITY}, "
                         "rrr3_bringup.scheduling's per-node offsets; repeatable)")
    ap.add_argument("--profile", action="append", default=[], metavar="NODE",
                    help="run NODE under cProfile (NODE.prof in the --keep folder; repeatable)")
    ap.add_argument("--no-loop-profile", action="store_true",
                    help="run the nodes without RRR3_LOOP_PROFILE=1 (no per-period sections)")
    ap.add_argument("--tree", action="append", default=[], metavar="DIR",
                    help="run the graph of the tree DIR (its installed executables, launch "
                         "parameters and tools/env.sh); repeatable: the trees' runs alternate; "
                         "the keys are then realtime_processes_trees (the table)")
    ap.add_argument("--record", choices=("no", "yes", "both"), default="no",
                    help="with the recorder (its bag in the run's folder), without, or both "
                         "(alternating)")
    ap.add_argument("--count-deliveries", action="store_true",
                    help="run the delivery counter beside the graph (published messages and "
                         "deliveries per topic and per node, the same for every tree)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    trees: list[Tree | None] = [Tree(Path(t)) for t in a.tree] or [None]
    records = {"no": [False], "yes": [True], "both": [False, True]}[a.record]
    load0 = os.getloadavg()
    runs = []
    for i in range(a.repeat):
        for record in records:
            for tree in trees:
                runs.append(_run(a, i, tree, record, False))
    if a.count_deliveries:  # runs of their own: the counter's reader is one more delivery
        for record in records:
            for tree in trees:
                runs.append(_run(a, a.repeat, tree, record, True))
    load1 = os.getloadavg()
    meta = {"seconds": a.seconds, "mode": a.mode, "repeat": a.repeat, "taskset": a.taskset,
            "set": a.set or [], "partner": a.partner, "fifo": a.fifo,
            "loop_profile": not a.no_loop_profile, "loadavg_before": load0,
            "loadavg_after": load1, "cpus": os.cpu_count()}
    if a.tree or a.record != "no":
        summary = compare(runs)
        print(json.dumps(summary, indent=1))
        print(table(summary))
        print(f"load average before {load0}, after {load1}")
        if not a.no_write:
            merge_bench_keys({"realtime_processes_trees": {"summary": summary, "meta": meta,
                                                           "runs": runs}})
        return 0
    worst = max(runs, key=lambda r: (r["missed_fraction"], r["lateness_p99_ms"] or 0.0))
    prefix = "realtime_processes" if a.partner == "cell" else "realtime_processes_echo"
    keys = {"realtime_processes_missed_fraction": worst["missed_fraction"],
            "realtime_processes_rtf": worst["real_time_factor"],
            "realtime_processes_lateness_p50_ms": worst["lateness_p50_ms"],
            "realtime_processes_lateness_p99_ms": worst["lateness_p99_ms"],
            "realtime_processes_lateness_max_ms": worst["lateness_max_ms"],
            "realtime_processes_deadline_misses": worst["deadline_misses"],
            "realtime_processes_watchdog_trips": worst["watchdog_trips"],
            "realtime_processes_cpu_s": worst["cpu_s"],
            "realtime_processes_cpu_per_s_running": worst["cpu_per_s_running"],
            "realtime_processes_per_period": worst["per_period"],
            "realtime_processes_runs": runs,
            "realtime_processes_meta": meta}
    keys = {prefix + k[len("realtime_processes"):]: v for k, v in keys.items()}
    print(json.dumps({k: v for k, v in keys.items() if not k.endswith("_runs")}, indent=1))
    if not a.no_write:
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
