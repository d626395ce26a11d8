#!/usr/bin/env python3
"""Benchmark: the floor of a 1 kHz round trip between two rclpy processes on this machine
("where the machine is the limit").

Not the cell: two bare processes with the cell's message types and QoS, each on its own wait
set (rrr3_common.own_loop, no executor), so what is measured is rclpy + Fast DDS + the OS, not
the nodes' work. ``ping`` steps at 1 kHz on the monotonic clock: at tick k it counts step k - 1
as missed when its answer has not arrived, publishes ActuatorState step k (STREAM_QOS, as the
simulator) and waits on its wait set until tick k + 1, taking answers. ``echo`` waits on its
wait set for ActuatorState and answers each with a TorqueCommand of the same step (GRAPH_QOS
reader, STREAM_LATE_JOINER_QOS writer, as the controller). ``--listeners N`` adds N processes
that only take /state (as a recorder does: every subscriber costs the publisher a delivery).

Measured per run: missed fraction, round-trip time (publish of k to the answer's take) p50 /
p99 / max, the mean time of one ``publish`` call, tick lateness p99, and CPU per step of each
side (``time.process_time`` over the stepping). With ``--fifo`` ping and echo run under
SCHED_FIFO 40 and a listener at 38 (``rrr3_bringup.scheduling``: the priorities cell_processes
gives the simulator, the controller and the recorder with ``realtime_priority:=40``), set right
after each process is started.

Run alone (not under pytest; the machine should be quiet):

    python -m rrr3_bringup.isolation python bench/bench_round_trip.py [--seconds 10]
        [--fifo] [--listeners 1] [--no-write]

Merges keys into results/bench/bench.json: round_trip_<variant>_missed_fraction,
_rtt_p50_ms, _rtt_p99_ms, _rtt_max_ms, _publish_us, _cpu_us_per_step (ping, echo),
round_trip_meta. Variants (without options, one after the other): ``plain``, ``fifo``,
``fifo_listener`` (FIFO + one listener), and ``round_trip_no_subscriber_publish_us`` (the publish
call with nobody matched: the serialisation and the call alone). ``--fifo`` / ``--listeners``
run one variant and only print (bench.json keeps the make bench variants).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from bench_results import merge_bench_keys  # noqa: E402  (tools/ is not a package)

STEP_S = 0.001
START_S = 30.0  # bound on discovery before the stepping
#: --fifo: the cell's realtime_priority; ping / echo / listener as simulator / controller / recorder
REALTIME_PRIORITY = 40


def _node(name: str):
    import rclpy

    rclpy.init()
    return rclpy.create_node(name)


def _stats(values_s) -> dict:
    import numpy as np

    if not len(values_s):
        return {"p50": None, "p99": None, "max": None}
    v = np.asarray(values_s) * 1e3
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max())}


def _take_until_quiet(loop, seconds: float) -> None:
    """Take and handle /state on ``loop`` until the ping is done: 0.5 s without a message after
    the first, at most START_S + seconds + 5 s in all."""
    end = time.monotonic() + START_S + seconds + 5.0
    last = None
    while time.monotonic() < end:
        loop.wait(0.5)
        if loop.take():
            last = time.monotonic()
        elif last is not None and time.monotonic() - last > 0.5:
            break


def role_ping(seconds: float, listeners: int, step_s: float = STEP_S) -> dict:
    """The stepping side (module docstring), a tick every ``step_s`` [s]; its numbers."""
    from rrr3_common.own_loop import OwnLoop
    from rrr3_common.qos import GRAPH_QOS, STREAM_QOS
    from rrr3_msgs.msg import ActuatorState, TorqueCommand

    node = _node("rt_ping")
    pub = node.create_publisher(ActuatorState, "state", STREAM_QOS)
    sent: dict = {}
    rtt: list = []
    answered = set()

    def on_answer(msg) -> None:
        t = sent.get(msg.step)
        if t is not None and msg.step not in answered:
            answered.add(msg.step)
            rtt.append(time.perf_counter() - t)

    sub = node.create_subscription(TorqueCommand, "command", on_answer, GRAPH_QOS)
    loop = OwnLoop(node, [(sub, on_answer, False)])
    end = time.monotonic() + START_S
    while pub.get_subscription_count() < 1 + listeners or sub.handle.get_publisher_count() < 1:
        if time.monotonic() > end:
            raise SystemExit("ping: the echo (and listeners) never matched")
        time.sleep(0.01)
    time.sleep(1.0)  # let the matches settle (reliable writers' first heartbeats)
    msg = ActuatorState(position=[0.0] * 3, velocity=[0.0] * 3, acceleration=[0.0] * 3,
                        effort=[0.0] * 3)
    n = int(round(seconds / step_s))
    missed, lateness, publish_s = 0, [], 0.0
    t0 = time.monotonic() + 0.01
    c0 = time.process_time()
    for k in range(n):
        due = t0 + k * step_s
        while True:
            now = time.monotonic()
            if now >= due:
                break
            loop.wait(due - now)
            loop.take()
        lateness.append(now - due)
        if k and (k - 1) not in answered:
            missed += 1
        msg.step = k
        a = time.perf_counter()
        sent[k] = a
        pub.publish(msg)
        publish_s += time.perf_counter() - a
    end = time.monotonic() + 0.05
    while time.monotonic() < end:  # the last answer
        loop.wait(end - time.monotonic())
        loop.take()
    cpu = time.process_time() - c0
    r = _stats(rtt)
    return {"steps": n, "missed_fraction": missed / max(1, n - 1), "answered": len(answered),
            "rtt_p50_ms": r["p50"], "rtt_p99_ms": r["p99"], "rtt_max_ms": r["max"],
            "late_p99_ms": _stats(lateness)["p99"], "publish_us": publish_s / n * 1e6,
            "cpu_us_per_step_ping": cpu / n * 1e6}


def role_echo(seconds: float) -> dict:
    """The answering side: one TorqueCommand per ActuatorState taken; its CPU per answer."""
    from rrr3_common.own_loop import OwnLoop
    from rrr3_common.qos import GRAPH_QOS, STREAM_LATE_JOINER_QOS
    from rrr3_msgs.msg import ActuatorState, TorqueCommand

    node = _node("rt_echo")
    pub = node.create_publisher(TorqueCommand, "command", STREAM_LATE_JOINER_QOS)
    cmd = TorqueCommand(effort=[0.0] * 3)
    count = [0, 0.0]

    def on_state(msg) -> None:
        if count[0] == 0:
            count[1] = time.process_time()
        count[0] += 1
        cmd.step = msg.step
        pub.publish(cmd)

    sub = node.create_subscription(ActuatorState, "state", on_state, GRAPH_QOS)
    loop = OwnLoop(node, [(sub, on_state, False)])
    _take_until_quiet(loop, seconds)
    cpu = time.process_time() - count[1] if count[0] else 0.0
    return {"answered": count[0], "cpu_us_per_step_echo": cpu / max(1, count[0]) * 1e6}


def role_listen(seconds: float) -> dict:
    """A passive reader of /state (as a recorder)."""
    from rrr3_common.own_loop import OwnLoop
    from rrr3_common.qos import GRAPH_QOS
    from rrr3_msgs.msg import ActuatorState

    node = _node("rt_listen")
    got = [0]

    def on_state(_msg) -> None:
        got[0] += 1

    sub = node.create_subscription(ActuatorState, "state", on_state, GRAPH_QOS)
    loop = OwnLoop(node, [(sub, on_state, False)])
    _take_until_quiet(loop, seconds)
    return {"taken": got[0]}


def no_subscriber_publish_us(n: int = 5000) -> float:
    """The publish call of an ActuatorState with nobody matched [us]: serialisation and call."""
    from rrr3_common.qos import STREAM_QOS
    from rrr3_msgs.msg import ActuatorState

    node = _node("rt_alone")
    pub = node.create_publisher(ActuatorState, "alone", STREAM_QOS)
    msg = ActuatorState(position=[0.0] * 3, velocity=[0.0] * 3, acceleration=[0.0] * 3,
                        effort=[0.0] * 3)
    for _ in range(200):
        pub.publish(msg)
    a = time.perf_counter()
    for _ in range(n):
        pub.publish(msg)
    return (time.perf_counter() - a) / n * 1e6


def _kill_group(proc) -> None:
    """SIGKILL the process group of ``proc`` (started with start_new_session), if still there."""
    with contextlib.suppress(ProcessLookupError):  # it exited in between
        os.killpg(proc.pid, signal.SIGKILL)


def _result(proc, role: str, deadline: float, hung: list) -> str:
    """The JSON line a role printed. A role that printed it but did not exit by ``deadline`` is
    killed and named in ``hung`` (its numbers are whole: it prints them, flushed, before its
    teardown; rclpy's teardown has hung beside a stopped peer before, docs/processes.md "A
    teardown that does not end"); one without the line is an error."""
    try:
        out, _ = proc.communicate(timeout=max(0.1, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, _ = proc.communicate(timeout=10)
        hung.append(role)
        print(f"bench_round_trip: {role} (pid {proc.pid}) had not exited by the bound: killed",
              file=sys.stderr)
    for line in reversed(out.decode().strip().splitlines()):
        try:
            json.loads(line)
        except ValueError:  # not a result, or one cut off by the kill
            continue
        return line
    raise RuntimeError(f"{role}: no result (exit {proc.returncode})")


def run_variant(seconds: float, fifo: bool, listeners: int, step_s: float = STEP_S) -> dict:
    """One ping / echo (/ listeners) run in separate processes, the ping ticking every
    ``step_s`` [s]; the ping's and echo's numbers."""
    from rrr3_bringup.scheduling import child_priorities, set_fifo

    prio = child_priorities(REALTIME_PRIORITY if fifo else 0,
                            ("simulator", "controller", "recorder"))
    me = [sys.executable, str(Path(__file__).resolve())]
    procs = []

    def start(args, as_node):
        proc = subprocess.Popen(me + args, stdout=subprocess.PIPE, start_new_session=True)
        procs.append(proc)
        if as_node in prio:
            refused = set_fifo(proc.pid, prio[as_node])
            if refused:
                raise RuntimeError(refused)
        return proc

    try:
        lst = [start(["--role", "listen", "--seconds", str(seconds)], "recorder")
               for _ in range(listeners)]
        echo = start(["--role", "echo", "--seconds", str(seconds)], "controller")
        ping = start(["--role", "ping", "--seconds", str(seconds), "--listeners", str(listeners),
                      "--step-s", repr(step_s)], "simulator")
        bound = time.monotonic() + START_S + seconds + 20.0
        hung: list = []
        out_ping = _result(ping, "ping", bound, hung)
        out_echo = _result(echo, "echo", bound, hung)
        for p in lst:
            _result(p, "listen", bound, hung)
        bad = {role: proc.returncode for role, proc in (("ping", ping), ("echo", echo))
               if role not in hung and proc.returncode}
        if bad:
            raise RuntimeError(f"exit codes {bad}")
        r = json.loads(out_ping)
        r.update(json.loads(out_echo))
        r["exit_hung"] = hung
        return r
    finally:
        for p in procs:  # every group first, then the (bounded) waits
            if p.poll() is None:
                _kill_group(p)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                print(f"bench_round_trip: pid {p.pid} still there after SIGKILL", file=sys.stderr)


def main(argv=None) -> int:
    """Run the variants (or one role, for the child processes); merge the keys."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # the finally kills the children
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--fifo", action="store_true", help="only the SCHED_FIFO variant")
    ap.add_argument("--listeners", type=int, default=None, help="only this many listeners")
    ap.add_argument("--role", choices=("ping", "echo", "listen"), help=argparse.SUPPRESS)
    ap.add_argument("--step-s", type=float, default=STEP_S, help=argparse.SUPPRESS)
    ap.add_argument("--no-write", action="store_true", help="print only; leave bench.json alone")
    a = ap.parse_args(argv)
    if a.role:
        fn = {"ping": lambda: role_ping(a.seconds, a.listeners or 0, a.step_s),
              "echo": lambda: role_echo(a.seconds), "listen": lambda: role_listen(a.seconds)}
        print(json.dumps(fn[a.role]()), flush=True)
        return 0
    custom = a.fifo or a.listeners is not None
    if custom:
        variants = {"custom": (a.fifo, a.listeners or 0)}
    else:
        variants = {"plain": (False, 0), "fifo": (True, 0), "fifo_listener": (True, 1)}
    load0 = os.getloadavg()
    keys: dict = {}
    for name, (fifo, listeners) in variants.items():
        r = run_variant(a.seconds, fifo, listeners)
        print(f"bench_round_trip {name}: {json.dumps(r)}", flush=True)
        for k in ("missed_fraction", "rtt_p50_ms", "rtt_p99_ms", "rtt_max_ms", "late_p99_ms",
                  "publish_us", "cpu_us_per_step_ping", "cpu_us_per_step_echo", "exit_hung"):
            keys[f"round_trip_{name}_{k}"] = r[k]
    alone = subprocess.run([sys.executable, "-c",
                            f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
                            "import bench_round_trip as b; print(b.no_subscriber_publish_us())"],
                           capture_output=True, text=True, timeout=120)
    if alone.returncode or not alone.stdout.strip():
        raise SystemExit(f"bench_round_trip: the no-subscriber run failed (exit "
                         f"{alone.returncode}): {alone.stderr[-2000:]}")
    keys["round_trip_no_subscriber_publish_us"] = float(alone.stdout.strip().splitlines()[-1])
    keys["round_trip_meta"] = {"seconds": a.seconds, "loadavg_before": load0,
                               "loadavg_after": os.getloadavg(), "cpus": os.cpu_count(),
                               "realtime_priority": REALTIME_PRIORITY}
    print(json.dumps(keys, indent=1))
    if not a.no_write and not custom:
        merge_bench_keys(keys)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
