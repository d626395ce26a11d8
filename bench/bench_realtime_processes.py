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
#: --fifo: the cell's realtime_priority (rrr3_bringup.scheduling: simulator and controller at it,
#: the trajectory one below, as cell_processes -p realtime_priority:=40)
REALTIME_PRIORITY = 40
START_S = 60.0     # bound on start-up (numba caches, discovery) on top of the run
EXIT_S = 10.0      # bound on each exit after SIGINT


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
        out[name] = {k: round(v, 3) for k, v in row.items()}
    return out


def run_once(seconds: float, mode: str, taskset: bool, folder: Path, sets=None,
             partner: str = "cell", profile=(), fifo=(), loop_profile: bool = True) -> dict:
    """One three-process realtime run of ``seconds``; the simulator's summary plus cpu_s and
    the exit codes. sets: extra parameters per node ({'simulator': {name: value}}); profile:
    node names run under cProfile (``<folder>/<name>.prof``; slower, for where the time goes).
    Raises RuntimeError when the run did not end within its bounds."""
    from rrr3_bringup.cell import launch_parameter_values

    values = launch_parameter_values(duration=str(seconds), timing="realtime", mode=mode)
    for node, extra in (sets or {}).items():
        values[node].update(extra)
    summary_path = folder / "summary.json"
    values["simulator"]["summary_path"] = str(summary_path)
    domain = 1 + (os.getpid() + 17) % 100
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"}
    env.pop(PROFILE_ENV, None)
    if loop_profile:
        env[PROFILE_ENV] = "1"
    cores = {"simulator": "0", "trajectory": "0", "controller": "1"}
    procs, logs, cpu = {}, {}, {}
    try:
        if partner == "echo":  # no trajectory: the path's start velocity would coast away
            values["simulator"]["initial_velocity"] = [0.0, 0.0, 0.0]
            values["simulator"]["start_after_clock_subscriber"] = False
            values["simulator"]["required_clock_subscribers"] = []
            values["simulator"]["disturbance.model"] = "none"  # zero torque: it must stay put
            values["simulator"]["disturbance.spec"] = ""
        for pkg, exe, name in NODES:
            if partner == "echo" and name == "trajectory":
                continue
            pfile = folder / f"{name}.yaml"
            pfile.write_text(yaml.dump({"/**": {"ros__parameters": values[name]}}))
            cmd = [find_executable(pkg, exe), "--ros-args", "-r", f"__node:={name}",
                   "--params-file", str(pfile)]
            if partner == "echo" and name == "controller":
                (folder / "echo.py").write_text(ECHO)
                cmd = [sys.executable, str(folder / "echo.py")]
            if name in profile:
                cmd = [sys.executable, "-m", "cProfile", "-o", str(folder / f"{name}.prof")] + cmd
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
        deadline = time.monotonic() + START_S + 2.0 * seconds
        cpu0: dict = {}  # CPU [s] of each process when the clock started (start-up excluded)
        while time.monotonic() < deadline:
            if not cpu0 and "clock running" in (folder / "simulator.log").read_text():
                cpu0 = {n: _cpu_s(p.pid) for n, p in procs.items() if p.poll() is None}
                t_clock = time.monotonic()
            pid, status, usage = os.wait4(sim.pid, os.WNOHANG)
            if pid:
                sim.returncode = os.waitstatus_to_exitcode(status)
                cpu["simulator"] = usage.ru_utime + usage.ru_stime
                break
            time.sleep(0.05)
        else:
            raise RuntimeError(f"the simulator did not end within {START_S + 2 * seconds:.0f} s; "
                               f"logs in {folder}")
        others = [n for n in ("trajectory", "controller") if n in procs]
        for name in others:
            if procs[name].poll() is None:
                cpu[name] = _cpu_s(procs[name].pid)
                procs[name].send_signal(signal.SIGINT)
        codes: dict[str, int | None] = {"simulator": sim.returncode}
        for name in others:
            try:
                codes[name] = procs[name].wait(timeout=EXIT_S)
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
        return {**summary, "cpu_s": cpu, "cpu_running_s": cpu_running,
                "cpu_per_s_running": cpu_rate, "exit_codes": codes,
                "loop_profiles": {n: p for n, p in profiles.items() if p is not None}}
    finally:
        for p in procs.values():  # only the process groups this run made
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=EXIT_S)
        for f in logs.values():
            f.close()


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
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    runs = []
    for i in range(a.repeat):
        with tempfile.TemporaryDirectory(prefix="rrr3_rt_bench_") as tmp:
            folder = Path(a.keep) / f"run{i}" if a.keep else Path(tmp)
            folder.mkdir(parents=True, exist_ok=True)
            r = run_once(a.seconds, a.mode, a.taskset, folder, _parse_sets(a.set), a.partner,
                         a.profile, a.fifo, not a.no_loop_profile)
        r["per_period"] = _per_period(r)
        steps = max(1, r["steps"])
        r["missed_fraction"] = r["missed_commands"] / steps
        runs.append(r)
        print(json.dumps({k: r[k] for k in ("steps", "real_time_factor", "missed_commands",
                                            "missed_fraction", "deadline_misses", "lateness_p50_ms",
                                            "lateness_p99_ms", "lateness_max_ms", "watchdog_trips",
                                            "stale_commands", "refused_commands", "cpu_s",
                                            "cpu_per_s_running", "per_period",
                                            "exit_codes", "error")}), flush=True)
    load1 = os.getloadavg()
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
            "realtime_processes_meta": {"seconds": a.seconds, "mode": a.mode, "repeat": a.repeat,
                                        "taskset": a.taskset, "set": a.set or [],
                                        "partner": a.partner,
                                        "loop_profile": not a.no_loop_profile,
                                        "loadavg_before": load0,
                                        "loadavg_after": load1, "cpus": os.cpu_count()}}
    keys = {prefix + k[len("realtime_processes"):]: v for k, v in keys.items()}
    print(json.dumps({k: v for k, v in keys.items() if not k.endswith("_runs")}, indent=1))
    if not a.no_write:
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
