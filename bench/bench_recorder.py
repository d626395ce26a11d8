"""Does the recorder keep up at 1 kHz? (not a test)

Merges into results/bench/bench.json:
  recorder_write_us_per_msg   wall time of the recorder's receive-to-disk path per message [us]
                              (RecorderNode._on_message on serialized CDR, no DDS: live coverage,
                              MCAP write, time-based flush), min of BENCH_REPEATS
  recorder_1khz               the recorder executable as its own process, a publisher process
                              sending the cell's 7 per-step topics with step numbers from a 1 kHz
                              timer for BENCH_RECORDER_S s (default 5): steps sent, messages
                              recorded, steps missing in the bag (the recorder's own live coverage
                              in metadata custom_data), the recorder's CPU use (utime + stime over
                              the publishing time, from /proc), the 1-minute load average
Machine load matters (2 cores shared): say so when quoting these.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "bench" / "bench.json"
SECONDS = float(os.environ.get("BENCH_RECORDER_S", "5.0"))
REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
DT_NS = 1_000_000
TOPICS = {
    "clock": "rosgraph_msgs/msg/Clock",
    "actuators/state": "rrr3_msgs/msg/ActuatorState",
    "actuators/command": "rrr3_msgs/msg/TorqueCommand",
    "platform/state": "rrr3_msgs/msg/PlatformState",
    "disturbance": "rrr3_msgs/msg/Disturbance",
    "setpoint": "rrr3_msgs/msg/CartesianSetpoint",
    "controller/status": "rrr3_msgs/msg/ControllerStatus",
}


def _messages(k: int):
    """One message per topic for step k (stamps on the 1 ms grid)."""
    from rrr3_recording.bag_io import message_class

    out = {}
    sec, nsec = divmod(k * DT_NS, 1_000_000_000)
    for topic, typ in TOPICS.items():
        m = message_class(typ)()
        stamp = m.clock if topic == "clock" else m.header.stamp
        stamp.sec, stamp.nanosec = sec, nsec
        if hasattr(m, "step"):
            m.step = k
        if hasattr(m, "effort") and topic == "actuators/command":
            m.effort = [0.1, 0.2, 0.3]
        out[topic] = m
    return out


def publisher(seconds: float) -> int:
    """Child process: wait for the recorder's subscriptions, then publish step k every 1 ms."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rrr3_common.qos import GRAPH_QOS
    from rrr3_recording.bag_io import message_class

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pubs = {t: node.create_publisher(message_class(typ), t, GRAPH_QOS) for t, typ in TOPICS.items()}
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 30.0
    while (
        any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < deadline
    ):
        ex.spin_once(timeout_sec=0.05)
    time.sleep(1.0)  # discovery is asymmetric: let the recorder match us too
    msgs = _messages(0)
    state = {"k": 0}
    n = int(round(seconds * 1e9 / DT_NS))

    def tick():
        k = state["k"]
        if k >= n:
            return
        sec, nsec = divmod(k * DT_NS, 1_000_000_000)
        for topic, m in msgs.items():
            stamp = m.clock if topic == "clock" else m.header.stamp
            stamp.sec, stamp.nanosec = sec, nsec
            if hasattr(m, "step"):
                m.step = k
            pubs[topic].publish(m)
        state["k"] = k + 1

    node.create_timer(DT_NS * 1e-9, tick)
    t0 = time.monotonic()
    print("publishing", flush=True)
    while state["k"] < n and time.monotonic() - t0 < 10 * seconds + 30:
        ex.spin_once(timeout_sec=0.01)
    wall = time.monotonic() - t0
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    print(json.dumps({"steps": state["k"], "wall_s": wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def write_path_us() -> float:
    """us per message of RecorderNode._on_message (serialized CDR in, MCAP out), no DDS."""
    import rclpy
    from rclpy.serialization import serialize_message

    from rrr3_recording.recorder import RecorderNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    tmp = Path(tempfile.mkdtemp(prefix="rrr3_bench_rec_"))
    best = float("inf")
    try:
        for r in range(REPEATS):
            rec = RecorderNode(
                tmp / f"bag{r}",
                topics={f"/{t}": typ for t, typ in TOPICS.items()},
                context=ctx,
                status_period=0.0,
            )
            n = 3000
            payloads = [
                (t, serialize_message(m)) for k in range(n) for t, m in _messages(k).items()
            ]
            recs = {f"/{t}": rec._t[f"/{t}"] for t in TOPICS}
            t0 = time.perf_counter()
            for t, data in payloads:
                rec._on_message(recs[f"/{t}"], recs[f"/{t}"].sub, data)
            best = min(best, 1e6 * (time.perf_counter() - t0) / len(payloads))
            assert rec.coverage()["missing"] == 0
            rec.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        shutil.rmtree(tmp, ignore_errors=True)
    return best


def end_to_end() -> dict:
    """The recorder_1khz measurement (module docstring): its numbers."""
    import yaml

    tmp = Path(tempfile.mkdtemp(prefix="rrr3_bench_rec_"))
    bag = tmp / "bag"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rrr3_recording.recorder",
            "--ros-args",
            "-p",
            f"output_dir:={bag}",
            "-p",
            "topics:=" + json.dumps(list(TOPICS)).replace('"', "'"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    pub = None
    assert rec.stdout is not None
    try:
        for line in rec.stdout:
            if line.rstrip().endswith("ready"):
                break
        pub = subprocess.Popen(
            [sys.executable, __file__, "--publisher", str(SECONDS)],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
        )
        assert pub.stdout is not None and pub.stdout.readline().strip() == "publishing"
        cpu0, t0 = _cpu_s(rec.pid), time.monotonic()
        result = json.loads(pub.stdout.readline())
        cpu1, t1 = _cpu_s(rec.pid), time.monotonic()
        pub.wait(timeout=30)
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(timeout=60)
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        live = json.loads(meta["custom_data"]["rrr3_recorder.coverage"])
        return {
            "publish_rate_hz": 1 / (DT_NS * 1e-9),
            "seconds": SECONDS,
            "steps_sent": result["steps"],
            "publisher_wall_s": result["wall_s"],
            "messages_recorded": meta["message_count"],
            "messages_sent": result["steps"] * len(TOPICS),
            "steps_missing": live["missing"],
            "gaps": live["gaps"],
            "recorder_cpu_fraction": (cpu1 - cpu0) / (t1 - t0),
            "load_avg_1min": os.getloadavg()[0],
        }
    finally:
        for p in (pub, rec):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    """Measure both (module docstring), merge the keys into results/bench/bench.json."""
    us = write_path_us()
    print(
        f"recorder write path {us:6.1f} us/message (budget at 1 kHz x {len(TOPICS)} topics: "
        f"{1e6 / (1000 * len(TOPICS)):.0f} us)",
        flush=True,
    )
    e2e = end_to_end()
    print(
        f"recorder at 1 kHz: {e2e['messages_recorded']} of {e2e['messages_sent']} messages, "
        f"{e2e['steps_missing']} steps missing, "
        f"CPU {100 * e2e['recorder_cpu_fraction']:.0f} % of a core, "
        f"load {e2e['load_avg_1min']:.1f}",
        flush=True,
    )
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.update(
        {
            "recorder_write_us_per_msg": us,
            "recorder_1khz": e2e,
            "recorder_bench_info": {
                "repeats": REPEATS,
                "cpus": os.cpu_count(),
                "python": platform.python_version(),
                "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            },
        }
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"merged into {OUT}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--publisher":
        sys.exit(publisher(float(sys.argv[2])))
    sys.exit(main())
