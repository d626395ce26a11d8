"""The recorder as its own process beside the cell's executables, started by hand the way a ROS
user does it (docs/recording.md, "Recording beside the running nodes"):

    recorder   --ros-args -p output_dir:=BAG
    trajectory, controller
    simulator  --ros-args -p duration:=2.0 -p required_subscribers:="['recorder']"
               -p start_after_clock_subscriber:=true

each a separate process in its own process group (installed executables, resolved through the
ament index as ``ros2 run`` does), the recorder started first, two CPU hogs spinning throughout.

* lossless: 2 s lockstep, exactly one message per step on every per-step topic, the
  trajectory's transient-local start window included (read back with rosbags' AnyReader);
* kill -9: the recorder is SIGKILLed mid-run; ``reindex`` rebuilds the bag; rosbags' AnyReader and
  the mcap library's reader open it and hold every step that a reader in the test process had
  received 0.5 s before the kill.

Every wait is bounded; only the process groups made here are killed.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from rrr3_recording.coverage import step_coverage

if not os.environ.get("ROS_DOMAIN_ID", "").strip():
    # run directly (not through tools/run_tests.sh, which locks one): a domain locked for this
    # process's life; a domain from the PID alone was shared once with another session's cell
    # (two simulators' step 0 in one bag)
    from rrr3_bringup.isolation import isolate

    isolate()
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

DT_NS = 1_000_000  # plant.yaml dt [ns]
# start-up on a loaded 2-core machine plus the run: a bound, not an expectation. A 3 s lockstep
# run beside the recorder takes ~12 s of wall time here (RTF 0.25); in the slowest phase seen (a
# fresh clone's suite, other lockstep runs at RTF 0.05) it did not end within 180 s.
OVERALL_S = 600.0
EXIT_S = 20.0
#: the per-step topics: one message per simulator step each
#: the simulator waits for the recorder on every topic it publishes (required_subscribers) and
#: for the trajectory's /clock subscription
#: command_timeout 30 s (default 5): under the two hogs and a loaded machine a lockstep step can
#: stall for several seconds when a sample or command is lost in transport, as Fast DDS repairs it
#: only after the writer's next heartbeat (3 s period by default); seen once in 10 runs (8.3 s at
#: step 1, load 10). The run then goes on and the bag is complete; the test is about the bag.
SIM_ARGS = ("-p", "required_subscribers:=['recorder']", "-p", "start_after_clock_subscriber:=true",
            "-p", "command_timeout:=30.0")
PER_STEP = (
    "/clock",
    "/actuators/state",
    "/actuators/command",
    "/platform/state",
    "/disturbance",
    "/controller/status",
    "/setpoint",
)


def _exe(pkg: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(pkg)) / "lib" / pkg / name
    assert path.is_file(), f"{path}: not installed (make build)"
    return str(path)


def _reader(name, stream, lines):
    for line in stream:
        lines.put((name, line.rstrip("\n")))
    lines.put((name, None))


class Procs:
    """Child processes, each in a process group of its own; their output lines in ``logs``.

    Local, not tests/process_support.py: this package suite runs as a pytest process of its own
    (tools/run_tests.sh) with neither tests/ on its path nor an installed copy to import."""

    def __init__(self):
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, list[str]] = {}
        self.lines: queue.Queue = queue.Queue()
        self.t0 = time.monotonic()

    def start(self, name, cmd, env=None):
        p = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
            start_new_session=True,
        )
        self.procs[name] = p
        self.logs[name] = []
        threading.Thread(target=_reader, args=(name, p.stdout, self.lines), daemon=True).start()
        return p

    def pump(self, timeout=0.05):
        try:
            name, line = self.lines.get(timeout=timeout)
        except queue.Empty:
            return
        while True:
            if line is not None:
                self.logs[name].append(f"{time.monotonic() - self.t0:7.2f} {line}")
            try:
                name, line = self.lines.get_nowait()
            except queue.Empty:
                return

    def wait_line(self, name, text, deadline):
        while not any(text in ln for ln in self.logs[name]):
            assert time.monotonic() < deadline, f"no {text!r} from {name}:\n{self.report()}"
            assert self.procs[name].poll() is None, f"{name} exited:\n{self.report()}"
            self.pump()

    def wait_exit(self, name, deadline):
        p = self.procs[name]
        while p.poll() is None and time.monotonic() < deadline:
            self.pump()
        assert p.poll() is not None, f"{name} still running:\n{self.report()}"
        return p.returncode

    def signal(self, name, sig):
        p = self.procs[name]
        if p.poll() is None:
            os.killpg(p.pid, sig)

    def report(self):
        return "\n".join(
            f"--- {n} (exit {self.procs[n].poll()}):\n" + "\n".join(log[-30:])
            for n, log in self.logs.items()
        )

    def close(self):
        for _name, p in self.procs.items():
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
        for p in self.procs.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=EXIT_S)


def _hog() -> list:
    return [sys.executable, "-c", "while True: pass"]


class StepObserver:
    """A reader of /controller/status in the test process (a context and executor of its own,
    spun in a thread): ``seen`` holds (monotonic receive time, step) of every message. It tells
    what the cell delivered before an instant, independent of the recorder under test: a lockstep
    cell can stall for seconds (a sample lost in transport waits for the writer's heartbeat)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from rrr3_common.qos import STREAM_QOS
        from rrr3_msgs.msg import ControllerStatus

        self.seen: list[tuple[float, int]] = []
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx)
        self._node = rclpy.create_node("kill_test_observer", context=self._ctx)
        self._node.create_subscription(ControllerStatus, "controller/status", self._on, STREAM_QOS)
        self._ex = SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg) -> None:
        self.seen.append((time.monotonic(), int(msg.step)))

    def _spin(self) -> None:
        with contextlib.suppress(Exception):  # the context shut down under it
            while self._ctx.ok():
                self._ex.spin_once(timeout_sec=0.05)

    def last_step_before(self, t: float) -> int:
        """The highest step received before monotonic time ``t`` (-1: none)."""
        return max((k for when, k in self.seen if when < t), default=-1)

    def close(self) -> None:
        self._ctx.try_shutdown()
        self._thread.join(timeout=5.0)
        self._node.destroy_node()


def run_cell_beside_recorder(
    tmp_path, duration, hogs=2, kill_recorder_after=None, recorder_args=(), recorder_env=None
):
    """Recorder first, then trajectory, controller, simulator (lockstep ``duration`` s).
    Returns (bag, procs, info); info['kill_wall']: monotonic time of the SIGKILL (if asked).
    ``kill_recorder_after``: SIGKILL the recorder this long [s wall] after it recorded the
    controller's first answer; recorder_env: extra environment of the recorder process."""
    bag = tmp_path / "bag"
    procs = Procs()
    info: dict[str, Any] = {}
    deadline = time.monotonic() + OVERALL_S
    try:
        if kill_recorder_after is not None:
            info["observer"] = StepObserver()
        for k in range(hogs):
            procs.start(f"hog{k}", _hog())
        procs.start(
            "recorder",
            [
                _exe("rrr3_recording", "recorder"),
                "--ros-args",
                "-p",
                f"output_dir:={bag}",
                *recorder_args,
            ],
            env=recorder_env,
        )
        procs.wait_line("recorder", "ready", deadline)
        procs.start("trajectory", [_exe("rrr3_control", "trajectory")])
        procs.start("controller", [_exe("rrr3_control", "controller")])
        # not needed for the recording; it keeps the simulator from re-sending step 0 while the
        # controller is still compiling (re-sends are real duplicates on the wire)
        procs.wait_line("controller", "controller ready", deadline)
        procs.start(
            "simulator",
            [_exe("rrr3_sim", "simulator"), "--ros-args", "-p", f"duration:={duration}", *SIM_ARGS],
        )
        if kill_recorder_after is not None:
            procs.wait_line("recorder", "first message on /controller/status", deadline)
            end = time.monotonic() + kill_recorder_after
            while time.monotonic() < end:
                procs.pump(0.01)
            procs.signal("recorder", signal.SIGKILL)
            info["kill_wall"] = time.monotonic()
            # the rest of the run records nothing: the simulator stops on SIGINT (exit 0, as
            # after its last step) instead of running its steps for nobody
            procs.signal("simulator", signal.SIGINT)
        rc = procs.wait_exit("simulator", deadline)
        assert rc == 0, f"simulator exit {rc}:\n{procs.report()}"
        if kill_recorder_after is None:
            # the recorder takes what is queued and finalises on SIGINT
            procs.signal("recorder", signal.SIGINT)
            rc = procs.wait_exit("recorder", time.monotonic() + EXIT_S)
            assert rc == 0, f"recorder exit {rc}:\n{procs.report()}"
        for name in ("controller", "trajectory"):
            procs.signal(name, signal.SIGINT)
        for name in ("controller", "trajectory"):
            procs.wait_exit(name, time.monotonic() + EXIT_S)
        return bag, procs, info
    finally:
        procs.close()
        if "observer" in info:
            info["observer"].close()


def _steps_by_topic(bag, raw=False):
    """topic -> list of step indices of its messages (step field, else stamp / dt); with raw,
    topic -> {step: [CDR payloads]} (rosbags' AnyReader)."""
    from rosbags.highlevel import AnyReader

    from rrr3_common.stamps import msg_stamp_ns
    from rrr3_recording.bag_io import fallback_typestore

    out: dict[str, Any] = {}
    with AnyReader([Path(bag)], default_typestore=fallback_typestore()) as reader:
        for conn, _ts, data in reader.messages():
            topic = conn.topic
            if topic == "/robot_description":   # once per run: no step, no stamp
                continue
            m: Any = reader.deserialize(data, conn.msgtype)
            if hasattr(m, "step") and topic != "/simulator/status":
                step = int(m.step)
            else:
                stamped = m.markers[0] if hasattr(m, "markers") else m  # MarkerArray: no header
                ns = msg_stamp_ns(m.clock if topic == "/clock" else stamped.header.stamp)
                assert ns % DT_NS == 0, (topic, ns)
                step = ns // DT_NS
            if raw:
                out.setdefault(topic, {}).setdefault(step, []).append(bytes(data))
            else:
                out.setdefault(topic, []).append(step)
    return out


def test_a_separate_recorder_under_cpu_contention_records_every_step(tmp_path):
    duration = 2.0
    n = int(round(duration * 1e9 / DT_NS))
    bag, procs, _ = run_cell_beside_recorder(tmp_path, duration, hogs=2)
    steps = _steps_by_topic(bag, raw=True)  # rosbags' AnyReader on the finalised bag
    resent = {}
    for topic in PER_STEP:
        got = steps.get(topic, {})
        assert got, f"{topic}: no message in the bag:\n{procs.report()}"
        # one distinct message per step; a repeat is only ever the same bytes again (the lockstep
        # simulator re-sends an unanswered sample after resend_period, the controller answers it)
        for k, payloads in got.items():
            assert len(set(payloads)) == 1, f"{topic}: step {k} recorded with different contents"
        resent[topic] = sum(len(p) - 1 for p in got.values())
        present = sorted(got)
        if topic == "/setpoint":  # published ahead by the lookahead: the run's steps exactly once
            assert [k for k in present if k < n] == list(range(n)), (
                topic,
                present[:5],
                len(present),
            )
            assert resent[topic] == 0, "the start window was recorded twice"
        else:
            assert present[0] == 0, f"{topic}: the start is missing (first step {present[0]})"
            gaps = step_coverage(present, 0, present[-1])["gaps"]
            assert not gaps, (f"{topic}: steps {gaps} missing mid-run (a reliable keep-last writer "
                              "dropped them before the recorder acknowledged: its history is too "
                              f"short for the stall; recorder log:\n{procs.report()}")
            assert present[-1] in (n - 1, n), (
                f"{topic}: the last step recorded is {present[-1]}, the run had {n}: the simulator "
                "ended before its last samples reached the recorder")
    print(f"re-sent (duplicates on the wire) per topic: {resent}")
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    live = json.loads(meta["custom_data"]["rrr3_recorder.coverage"])
    assert live["missing"] == 0 and live["gaps"] == 0, live  # the recorder's own verdict
    assert live["period_ns"] == DT_NS
    assert set(live["topics"]) == set(PER_STEP)  # every per-step topic tracked live


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_kill_9_loses_at_most_half_a_second_and_reindex_reopens_the_bag(tmp_path, storage):
    from mcap.reader import make_reader

    from rrr3_recording.bag_io import read_messages
    from rrr3_recording.reindex import reindex

    bag, procs, info = run_cell_beside_recorder(
        tmp_path, 3.0, hogs=0, kill_recorder_after=1.5, recorder_args=("-p", f"storage:={storage}")
    )
    assert not (bag / "metadata.yaml").exists()
    log = "\n".join(procs.logs["recorder"])
    # what the recorder had received by the kill: its log says when the first /actuators/state came
    result = reindex(bag)
    assert (bag / "metadata.yaml").is_file()
    msgs = read_messages(bag)  # rosbags' AnyReader
    assert msgs, log
    total = sum(len(v) for v in msgs.values())
    assert result["message_count"] == total
    # receive times are system time
    last_ns = max(t for v in msgs.values() for t, _ in v)
    first_ns = min(t for v in msgs.values() for t, _ in v)
    kill_unix = time.time() - (time.monotonic() - info["kill_wall"])
    lost_s = kill_unix - last_ns * 1e-9
    # at most 0.5 s lost: every step another reader had received 0.5 s before the kill is in
    # the bag (the cell's own pace, stalls included, is what that reader saw)
    steps = _steps_by_topic(bag)
    due = info["observer"].last_step_before(info["kill_wall"] - 0.5)
    assert due >= 0, "the observer saw no step in the first second: no test of the loss"
    got_last = max(steps["/controller/status"])
    assert got_last >= due, (
        f"the bag ends at step {got_last}; step {due} had reached another reader 0.5 s before "
        f"the kill (last recovered message {lost_s:.3f} s before the kill)")
    # nothing in between is missing: every per-step topic holds a contiguous run of steps from 0
    for topic in ("/actuators/state", "/controller/status", "/platform/state"):
        got = sorted(set(steps[topic]))
        assert got[0] == 0 and got == list(range(got[-1] + 1)), (topic, got[:3], len(got))
    if storage == "mcap":
        files = list(bag.glob("*.mcap"))
        assert len(files) == 1
        with open(files[0], "rb") as fh:
            n_mcap = sum(1 for _ in make_reader(fh).iter_messages())
        assert n_mcap == total
    print(
        f"{storage}: {total} messages recovered over {1e-9 * (last_ns - first_ns):.2f} s, "
        f"the last {lost_s * 1e3:.0f} ms before the kill"
    )
